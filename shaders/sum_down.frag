// Exact 2x2 sum reduction of rgb (texels outside the source count 0, nothing is reflected): the rest of
// the multiscale bloom's energy totals after shaders/bloom_sums.frag (reference: the float64 sums in
// tonemap.bloom_multiscale).
uniform sampler2D src;
out vec4 frag;
vec3 term(ivec2 q, ivec2 n) {
    if (q.x >= n.x || q.y >= n.y) return vec3(0.0);
    return texelFetch(src, q, 0).rgb;
}
void main() {
    ivec2 n = textureSize(src, 0);
    ivec2 p = ivec2(gl_FragCoord.xy) * 2;
    frag = vec4((term(p, n) + term(p + ivec2(1, 0), n)) + (term(p + ivec2(0, 1), n) + term(p + ivec2(1, 1), n)),
                0.0);
}
