// Jimenez's 13-tap down-sample as five overlapping groups of 2x2 boxes around source texel 2p
// (reference: nodeibl.algo.tonemap.down13), read from the two box grids of shaders/bloom_boxes.frag:
// `even` texel p + 1 + o / 2 is the box at even offset o from 2p, `odd` texel p + (o + 1) / 2 the box
// at odd offset o. KARIS 1 weights each group by 1/(1+luma); BRIGHT 1 passes on the even grid's alpha
// (the bright part's exact sum over the source box [2p, 2p+1]^2 inside the image).
#include "image_common.glsl"
uniform sampler2D even;
uniform sampler2D odd;
out vec4 frag;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec2 inv_e = 1.0 / vec2(textureSize(even, 0));
    vec2 inv_o = 1.0 / vec2(textureSize(odd, 0));
#define E(oy, ox) texel(even, p + 1 + ivec2(ox, oy) / 2, inv_e)
#define O(oy, ox) texel(odd, p + (ivec2(ox, oy) + 1) / 2, inv_o).rgb
    vec4 centre = E(0, 0);
    vec3 e = centre.rgb;
    vec3 g0 = ((O(-1, -1) + O(-1, 1)) + (O(1, -1) + O(1, 1))) * 0.25;
    vec3 b_nn = E(-2, -2).rgb, b_n0 = E(-2, 0).rgb, b_np = E(-2, 2).rgb;
    vec3 b_0n = E(0, -2).rgb, b_0p = E(0, 2).rgb;
    vec3 b_pn = E(2, -2).rgb, b_p0 = E(2, 0).rgb, b_pp = E(2, 2).rgb;
    vec3 g1 = ((b_nn + b_n0) + (b_0n + e)) * 0.25;
    vec3 g2 = ((b_n0 + b_np) + (e + b_0p)) * 0.25;
    vec3 g3 = ((b_0n + e) + (b_pn + b_p0)) * 0.25;
    vec3 g4 = ((e + b_0p) + (b_p0 + b_pp)) * 0.25;
#if BRIGHT
    float bright_sum = centre.a;
#else
    float bright_sum = 0.0;
#endif
#if KARIS
    float w0 = 0.5 / (1.0 + dot(g0, LUMA));
    float w1 = 0.125 / (1.0 + dot(g1, LUMA));
    float w2 = 0.125 / (1.0 + dot(g2, LUMA));
    float w3 = 0.125 / (1.0 + dot(g3, LUMA));
    float w4 = 0.125 / (1.0 + dot(g4, LUMA));
    vec3 num = w0 * g0 + w1 * g1 + w2 * g2 + w3 * g3 + w4 * g4;
    frag = vec4(num / (w0 + w1 + w2 + w3 + w4), bright_sum);
#else
    frag = vec4(g0 * 0.5 + ((g1 + g2) + (g3 + g4)) * 0.125, bright_sum);
#endif
}
