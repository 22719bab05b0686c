// Jimenez's 13-tap down-sample as five overlapping groups of 2x2 boxes read from the 6x6 source
// texels around 2p (reference: nodeibl.algo.tonemap.down13). BRIGHT 1 applies the soft-knee bright
// pass to every source texel first (the first level) and writes into alpha the exact sum (r+g+b) of
// the bright part over the source box [2p, 2p+1]^2 inside the image (the bloom's energy total starts
// there: shaders/bloom_sums.frag); KARIS 1 weights each group by 1/(1+luma).
#include "image_common.glsl"
#include "bloom_common.glsl"
uniform sampler2D src;
out vec4 frag;

// 2x2 box starting at source texel 2p + (ox, oy); T is main's local 6x6 array (constant indices
// after unrolling, so it stays in registers).
#define box(oy, ox) (((T[((oy) + 2) * 6 + (ox) + 2] + T[((oy) + 3) * 6 + (ox) + 2]) \
                      + (T[((oy) + 2) * 6 + (ox) + 3] + T[((oy) + 3) * 6 + (ox) + 3])) * 0.25)

void main() {
    ivec2 origin = ivec2(gl_FragCoord.xy) * 2 - 2;
    ivec2 n = textureSize(src, 0);
    vec2 inv = 1.0 / vec2(n);
    int xs[6];
    int ys[6];
    for (int i = 0; i < 6; ++i) {
        xs[i] = mirror_index(origin.x + i, n.x);
        ys[i] = mirror_index(origin.y + i, n.y);
    }
    vec3 T[36];
    for (int r = 0; r < 6; ++r) {
        for (int c = 0; c < 6; ++c) {
            vec3 v = texel(src, ivec2(xs[c], ys[r]), inv).rgb;
#if BRIGHT
            v = bright_soft_knee(v);
#endif
            T[r * 6 + c] = v;
        }
    }
    float bright_sum = 0.0;
#if BRIGHT
    ivec2 q = origin + 2;  // T[14] is source texel 2p
    for (int r = 0; r < 2; ++r) {
        for (int c = 0; c < 2; ++c) {
            vec3 v = T[(r + 2) * 6 + c + 2];
            bright_sum += (q.x + c < n.x && q.y + r < n.y) ? (v.r + v.g) + v.b : 0.0;
        }
    }
#endif
    vec3 e = box(0, 0);
    vec3 g0 = ((box(-1, -1) + box(-1, 1)) + (box(1, -1) + box(1, 1))) * 0.25;
    vec3 g1 = ((box(-2, -2) + box(-2, 0)) + (box(0, -2) + e)) * 0.25;
    vec3 g2 = ((box(-2, 0) + box(-2, 2)) + (e + box(0, 2))) * 0.25;
    vec3 g3 = ((box(0, -2) + e) + (box(2, -2) + box(2, 0))) * 0.25;
    vec3 g4 = ((e + box(0, 2)) + (box(2, 0) + box(2, 2))) * 0.25;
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
