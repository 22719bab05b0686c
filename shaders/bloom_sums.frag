// First 2x2-sum reduction of the multiscale bloom's energy totals, at half the first chain level's
// size: r = the bright part's total (the first level's alpha holds each 2x2 source box's exact sum,
// bloom_boxes.frag), g = W = the total of tent(up) at full resolution, as sum_j w(j) up(j) with the
// tent's per-axis column sums w (2 inside; at an odd full size the last two small texels lose 15/16
// and 1/16). Texels outside the level count 0. The rest of the pyramid is sum_down.frag.
// Branch-free with nearest textureLod reads (llvmpipe runs both sides of a branch, and its texelFetch
// costs more): an outside texel reads the clamped edge and is multiplied by 0.
#include "image_common.glsl"
uniform sampler2D level;   // first chain level (alpha: bright sums)
uniform sampler2D up;      // up chain at the first level's size (rgb)
uniform ivec2 out_size;    // full-resolution size
out vec4 frag;

float tent_sum(int j, int n_small, int n_out) {
    bool odd = (n_out & 1) == 1;
    return 2.0 - (odd && j == n_small - 1 ? 0.9375 : 0.0) - (odd && j == max(n_small - 2, 0) ? 0.0625 : 0.0);
}

vec2 term(ivec2 q, ivec2 n, vec2 inv) {
    float inside = (q.x < n.x && q.y < n.y) ? 1.0 : 0.0;
    vec3 u = texel(up, q, inv).rgb;
    float w = tent_sum(q.x, n.x, out_size.x) * tent_sum(q.y, n.y, out_size.y) * inside;
    return vec2(texel(level, q, inv).a * inside, w * ((u.r + u.g) + u.b));
}

void main() {
    ivec2 n = textureSize(level, 0);
    vec2 inv = 1.0 / vec2(n);
    ivec2 p = ivec2(gl_FragCoord.xy) * 2;
    frag = vec4((term(p, n, inv) + term(p + ivec2(1, 0), n, inv)) + (term(p + ivec2(0, 1), n, inv)
                + term(p + ivec2(1, 1), n, inv)), 0.0, 0.0);
}
