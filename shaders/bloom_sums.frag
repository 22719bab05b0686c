// First 2x2-sum reduction of the multiscale bloom's energy totals, at half the first chain level's
// size: r = the bright part's total (the first level's alpha holds each 2x2 source box's exact sum,
// bloom_down13.frag), g = W = the total of tent(up) at full resolution, as sum_j w(j) up(j) with the
// tent's per-axis column sums w (2 inside; at an odd full size the last two small texels lose 15/16
// and 1/16). Texels outside the level count 0. The rest of the pyramid is sum_down.frag.
uniform sampler2D level;   // first chain level (alpha: bright sums)
uniform sampler2D up;      // up chain at the first level's size (rgb)
uniform ivec2 out_size;    // full-resolution size
out vec4 frag;

float tent_sum(int j, int n_small, int n_out) {
    float w = 2.0;
    if ((n_out & 1) == 1) {
        if (j == n_small - 1) w -= 0.9375;
        if (j == max(n_small - 2, 0)) w -= 0.0625;
    }
    return w;
}

vec2 term(ivec2 q, ivec2 n) {
    if (q.x >= n.x || q.y >= n.y) return vec2(0.0);
    vec3 u = texelFetch(up, q, 0).rgb;
    float w = tent_sum(q.x, n.x, out_size.x) * tent_sum(q.y, n.y, out_size.y);
    return vec2(texelFetch(level, q, 0).a, w * ((u.r + u.g) + u.b));
}

void main() {
    ivec2 n = textureSize(level, 0);
    ivec2 p = ivec2(gl_FragCoord.xy) * 2;
    frag = vec4((term(p, n) + term(p + ivec2(1, 0), n)) + (term(p + ivec2(0, 1), n) + term(p + ivec2(1, 1), n)),
                0.0, 0.0);
}
