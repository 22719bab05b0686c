// One pass of a glare ray (reference: nodeibl.algo.glare.streak): out(p) = sum_i w_i in(p - i * step),
// i = 0..3, bilinear, zero off the image (the one-texel zero frame of glare_bright.frag, kept here).
// With HAS_BASE the ray's last pass adds `scale` times its sum to the star layer so far.
#include "image_common.glsl"
uniform sampler2D src;   // padded by one zero texel
uniform vec4 weights;    // a^(s i)
uniform vec2 step_px;    // s * d, texels
uniform float scale;
#if HAS_BASE
uniform sampler2D base;
#endif
out vec4 frag;

void main() {
    ivec2 n = textureSize(src, 0);
    ivec2 p = ivec2(gl_FragCoord.xy);
    if (p.x == 0 || p.y == 0 || p.x == n.x - 1 || p.y == n.y - 1) {
        frag = vec4(0.0);
        return;
    }
    vec2 inv = 1.0 / vec2(n);
    vec4 acc = vec4(0.0);
    for (int i = 0; i < 4; ++i) {
        acc += weights[i] * textureLod(src, (gl_FragCoord.xy - float(i) * step_px) * inv, 0.0);
    }
    acc *= scale;
#if HAS_BASE
    acc += texelFetch(base, p, 0);
#endif
    frag = acc;
}
