// Multiscale bloom up-sample: base + up_weight * tent(small) (HAS_BASE 0: no base), `small` being the
// level 2x coarser (size ceil(n / 2)). The tent is 3x3 bilinear taps one destination texel apart,
// weights (1 2 1)x(1 2 1)/16 (reference: nodeibl.algo.blur.tent_up); for an exact 2x ratio it
// collapses to 3x3 texels around m = p / 2 with per-axis weights (5, 10, 1)/16 for even p and
// (1, 10, 5)/16 for odd p, indices clamped (the same as clamping the bilinear coordinates; here
// CLAMP_TO_EDGE does the clamping).
// FINAL 1 is the last step, onto the full-resolution image: up_weight = intensity * bright / W with
// (bright, W) = the energy sums in the 1x1 texture `sums` (shaders/bloom_sums.frag), so the glow's
// total is rescaled on the GPU without a read-back (reference: tonemap.bloom_multiscale).
#include "image_common.glsl"
uniform sampler2D small;
#if HAS_BASE
uniform sampler2D base;
#endif
#if FINAL
uniform sampler2D sums;
uniform float intensity;
#else
uniform float up_weight;
#endif
out vec4 frag;

vec3 weights(int p) {
    return (p & 1) == 0 ? vec3(0.3125, 0.625, 0.0625) : vec3(0.0625, 0.625, 0.3125);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec2 inv = 1.0 / vec2(textureSize(small, 0));
    ivec2 m = p >> 1;
    vec3 wx = weights(p.x);
    vec3 wy = weights(p.y);
    vec3 acc = vec3(0.0);
    for (int a = 0; a < 3; ++a) {
        int y = m.y - 1 + a;
        vec3 row = wx[0] * texel(small, ivec2(m.x - 1, y), inv).rgb
                 + wx[1] * texel(small, ivec2(m.x, y), inv).rgb
                 + wx[2] * texel(small, ivec2(m.x + 1, y), inv).rgb;
        acc += wy[a] * row;
    }
#if FINAL
    vec2 s = texelFetch(sums, ivec2(0), 0).rg;
    float up_weight = s.y > 0.0 ? intensity * (s.x / s.y) : 0.0;
#endif
#if HAS_BASE
    frag = vec4(texelFetch(base, p, 0).rgb + up_weight * acc, 0.0);
#else
    frag = vec4(up_weight * acc, 0.0);
#endif
}
