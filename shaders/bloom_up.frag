// Multiscale bloom up-sample: base + up_weight * tent(small), `small` being the level 2x coarser (size
// ceil(n / 2)). The tent is 3x3 bilinear taps one destination texel apart, weights (1 2 1)x(1 2 1)/16
// (reference: nodeibl.algo.blur.tent_up); for an exact 2x ratio it collapses to 3x3 texels around
// m = p / 2 with per-axis weights (5, 10, 1)/16 for even p and (1, 10, 5)/16 for odd p, indices
// clamped (the same as clamping the bilinear coordinates; here CLAMP_TO_EDGE does the clamping).
// This is the second (y) half: `rows` holds the x half at every output column and source row
// (shaders/bloom_up_rows.frag), already multiplied by the weight when FINAL (the last step, onto the
// full-resolution image, whose weight is the energy rescale computed on the GPU).
#include "image_common.glsl"
uniform sampler2D rows;
uniform sampler2D base;
#if !FINAL
uniform float up_weight;
#endif
out vec4 frag;

vec3 tent_weights(int p) {
    return (p & 1) == 0 ? vec3(0.3125, 0.625, 0.0625) : vec3(0.0625, 0.625, 0.3125);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec2 inv = 1.0 / vec2(textureSize(rows, 0));
    int m = p.y >> 1;
    vec3 wy = tent_weights(p.y);
    vec3 acc = wy[0] * texel(rows, ivec2(p.x, m - 1), inv).rgb
             + wy[1] * texel(rows, ivec2(p.x, m), inv).rgb
             + wy[2] * texel(rows, ivec2(p.x, m + 1), inv).rgb;
#if FINAL
    frag = vec4(texelFetch(base, p, 0).rgb + acc, 0.0);
#else
    frag = vec4(texelFetch(base, p, 0).rgb + up_weight * acc, 0.0);
#endif
}
