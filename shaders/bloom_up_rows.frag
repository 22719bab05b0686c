// First (x) half of the multiscale bloom's tent up-sample (shaders/bloom_up.frag has the definition):
// at output column x and source row y of `small` (the level 2x coarser), the row term
// w(x)[0] small(m - 1, y) + w(x)[1] small(m, y) + w(x)[2] small(m + 1, y), m = x / 2, indices clamped
// by CLAMP_TO_EDGE. Why separate: the 3x3 tent then costs 3 + 3 taps per output texel instead of 9,
// and this half runs at the coarse level's height (reference: nodeibl.algo.blur.tent_up, x then y).
// FINAL 1 also scales the rows by up_weight = intensity * bright / W from the 1x1 texture `sums`
// (shaders/bloom_sums.frag), so the full-resolution half reads no extra texture.
#include "image_common.glsl"
uniform sampler2D small;
#if FINAL
uniform sampler2D sums;
uniform float intensity;
#endif
out vec4 frag;

vec3 tent_weights(int p) {
    return (p & 1) == 0 ? vec3(0.3125, 0.625, 0.0625) : vec3(0.0625, 0.625, 0.3125);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec2 inv = 1.0 / vec2(textureSize(small, 0));
    int m = p.x >> 1;
    vec3 wx = tent_weights(p.x);
    vec3 row = wx[0] * texel(small, ivec2(m - 1, p.y), inv).rgb
             + wx[1] * texel(small, ivec2(m, p.y), inv).rgb
             + wx[2] * texel(small, ivec2(m + 1, p.y), inv).rgb;
#if FINAL
    vec2 s = texelFetch(sums, ivec2(0), 0).rg;
    row *= s.y > 0.0 ? intensity * (s.x / s.y) : 0.0;
#endif
    frag = vec4(row, 0.0);
}
