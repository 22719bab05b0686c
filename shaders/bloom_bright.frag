// The seed method's full-resolution bright pass.
#include "bloom_common.glsl"
uniform sampler2D src;
out vec4 frag;
void main() {
    frag = vec4(bright_seed(texelFetch(src, ivec2(gl_FragCoord.xy), 0).rgb), 0.0);
}
