// base * base_weight + up_weight * bilinear(small) at this texel (reference: blur.bilinear_up);
// with HAS_BASE 0 just the upsampled level; SAME_SIZE 1 (scale 1) reads `small` texel for texel.
#include "image_common.glsl"
uniform sampler2D small;
uniform float scale;       // how many times coarser `small` is (2^k)
uniform float up_weight;
#if HAS_BASE
uniform sampler2D base;
#endif
out vec4 frag;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
#if SAME_SIZE
    vec4 up = texelFetch(small, p, 0) * up_weight;
#else
    vec4 up = bilinear(small, level_coord(p, scale)) * up_weight;
#endif
#if HAS_BASE
    frag = texelFetch(base, p, 0) + up;
#else
    frag = up;
#endif
}
