// One axis of a separable Gaussian with reflected borders (reference: nodeibl.algo.blur.gauss_1d).
#include "image_common.glsl"
#define MAX_RADIUS 64
uniform sampler2D src;
uniform ivec2 axis;       // (1, 0): along x; (0, 1): along y
uniform int radius;
uniform float weights[MAX_RADIUS + 1];  // half kernel, weights[0] at the centre
out vec4 frag;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 acc = fetch_mirror(src, p) * weights[0];
    for (int j = 1; j <= radius; ++j) {
        acc += (fetch_mirror(src, p - axis * j) + fetch_mirror(src, p + axis * j)) * weights[j];
    }
    frag = acc;
}
