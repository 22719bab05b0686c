// 2x2 box average into the next pyramid level (reference: nodeibl.algo.blur.box_down). The odd last
// row/column overhangs by one texel, where CLAMP_TO_EDGE reads the same texel as the reflection.
// BRIGHT 1 applies the seed bloom's bright pass to each source texel first, so the full-resolution
// bright image is never written (reference: tonemap.bloom_seed, whose blur starts with this box).
#if BRIGHT
#include "bloom_common.glsl"
#define TAP(d) vec4(bright_seed(textureLod(src, (c + (d)) * inv, 0.0).rgb), 0.0)
#else
#define TAP(d) textureLod(src, (c + (d)) * inv, 0.0)
#endif
uniform sampler2D src;
out vec4 frag;
void main() {
    vec2 inv = 1.0 / vec2(textureSize(src, 0));
    vec2 c = 2.0 * gl_FragCoord.xy;  // the corner between source texels 2p and 2p + 1
    frag = ((TAP(vec2(-0.5, -0.5)) + TAP(vec2(-0.5, 0.5))) + (TAP(vec2(0.5, -0.5)) + TAP(vec2(0.5, 0.5)))) * 0.25;
}
