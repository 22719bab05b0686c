// Exact 2x2 sum reduction (texels outside the source count 0, nothing is reflected); BRIGHT 1 sums
// the soft-knee bright part instead (reference: the float64 sums in tonemap.bloom_multiscale).
#include "bloom_common.glsl"
uniform sampler2D src;
out vec4 frag;
vec3 term(ivec2 q, ivec2 n) {
    if (q.x >= n.x || q.y >= n.y) return vec3(0.0);
    vec3 v = texelFetch(src, q, 0).rgb;
#if BRIGHT
    v = bright_soft_knee(v);
#endif
    return v;
}
void main() {
    ivec2 n = textureSize(src, 0);
    ivec2 p = ivec2(gl_FragCoord.xy) * 2;
    frag = vec4((term(p, n) + term(p + ivec2(1, 0), n)) + (term(p + ivec2(0, 1), n) + term(p + ivec2(1, 1), n)),
                0.0);
}
