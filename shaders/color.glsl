// Colour conventions, the GLSL twin of nodeibl/color.py (tests/test_color.py compares them).
#ifndef NODEIBL_COLOR_GLSL
#define NODEIBL_COLOR_GLSL

// Rec. 709 luminance weights of linear sRGB primaries (color.REC709_Y).
const vec3 LUMA = vec3(0.2126, 0.7152, 0.0722);

// IEC 61966-2-1, power segment extended above 1, linear segment below 0 (color.srgb_encode).
vec3 srgb_encode(vec3 x) {
    vec3 hi = 1.055 * pow(max(x, vec3(0.0031308)), vec3(1.0 / 2.4)) - 0.055;
    return mix(hi, x * 12.92, lessThanEqual(x, vec3(0.0031308)));
}

// Exact inverse of srgb_encode (color.srgb_decode).
vec3 srgb_decode(vec3 v) {
    vec3 hi = pow((max(v, vec3(0.04045)) + 0.055) / 1.055, vec3(2.4));
    return mix(hi, v / 12.92, lessThanEqual(v, vec3(0.04045)));
}

// x^(1/gamma) of the non-negative part (color.gamma_encode with inv_gamma = 1/gamma).
vec3 gamma_encode(vec3 x, float inv_gamma) {
    return pow(max(x, vec3(0.0)), vec3(inv_gamma));
}

#endif
