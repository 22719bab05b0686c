// 2x2 box average into the next pyramid level (reference: nodeibl.algo.blur.box_down).
#include "image_common.glsl"
uniform sampler2D src;
out vec4 frag;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) * 2;
    frag = ((fetch_mirror(src, p) + fetch_mirror(src, p + ivec2(0, 1)))
            + (fetch_mirror(src, p + ivec2(1, 0)) + fetch_mirror(src, p + ivec2(1, 1)))) * 0.25;
}
