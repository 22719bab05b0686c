// The 2x2 source boxes the 13-tap down-sample (shaders/bloom_down13.frag) combines, both grids in one
// pass. Why: each of the 13-tap's 13 boxes is shared by up to 4 neighbouring outputs; computing every
// box once reads 9 source texels per output instead of 36. Output texel j of `even_box` holds the box
// whose first source texel is 2j - 2 (the boxes at even offsets from 2p, p = j - 1), of `odd_box` the
// box starting at 2j - 1 (odd offsets), source indices reflected like nodeibl.algo.blur.mirror_index,
// summed in the order of the reference (nodeibl.algo.tonemap.down13).
// BRIGHT 1 applies the soft-knee bright pass to every source texel first (the first chain level) and
// writes into the even box's alpha the exact sum (r+g+b) of the bright part over the box's texels
// inside the image (the bloom's energy total starts there: shaders/bloom_sums.frag).
#include "image_common.glsl"
#include "bloom_common.glsl"
uniform sampler2D src;
layout(location = 0) out vec4 even_box;
layout(location = 1) out vec4 odd_box;

void main() {
    ivec2 n = textureSize(src, 0);
    vec2 inv = 1.0 / vec2(n);
    ivec2 q = ivec2(gl_FragCoord.xy) * 2 - 2;
    int xs[3];
    int ys[3];
    for (int i = 0; i < 3; ++i) {
        xs[i] = mirror_index(q.x + i, n.x);
        ys[i] = mirror_index(q.y + i, n.y);
    }
    vec3 T[9];  // T[r * 3 + c]: source texel (q.x + c, q.y + r)
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) {
            vec3 v = texel(src, ivec2(xs[c], ys[r]), inv).rgb;
#if BRIGHT
            v = bright_soft_knee(v);
#endif
            T[r * 3 + c] = v;
        }
    }
    float bright_sum = 0.0;
#if BRIGHT
    bool x0 = q.x >= 0 && q.x < n.x, x1 = q.x + 1 >= 0 && q.x + 1 < n.x;
    bool y0 = q.y >= 0 && q.y < n.y, y1 = q.y + 1 >= 0 && q.y + 1 < n.y;
    bright_sum += (x0 && y0) ? (T[0].r + T[0].g) + T[0].b : 0.0;
    bright_sum += (x1 && y0) ? (T[1].r + T[1].g) + T[1].b : 0.0;
    bright_sum += (x0 && y1) ? (T[3].r + T[3].g) + T[3].b : 0.0;
    bright_sum += (x1 && y1) ? (T[4].r + T[4].g) + T[4].b : 0.0;
#endif
    even_box = vec4(((T[0] + T[3]) + (T[1] + T[4])) * 0.25, bright_sum);
    odd_box = vec4(((T[4] + T[7]) + (T[5] + T[8])) * 0.25, 0.0);
}
