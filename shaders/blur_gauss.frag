// One axis of a separable Gaussian with reflected borders (reference: nodeibl.algo.blur.gauss_1d).
#include "image_common.glsl"
#define MAX_RADIUS 64
uniform sampler2D src;
uniform ivec2 axis;       // (1, 0): along x; (0, 1): along y
uniform int radius;
uniform float weights[MAX_RADIUS + 1];  // half kernel, weights[0] at the centre
out vec4 frag;
vec4 tap(ivec2 p, int along, int n) {  // reflect only the coordinate along the blur axis
    int m = mirror_index(along, n);
    return texelFetch(src, axis.x == 1 ? ivec2(m, p.y) : ivec2(p.x, m), 0);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 size = textureSize(src, 0);
    int n = axis.x == 1 ? size.x : size.y;
    int c = axis.x == 1 ? p.x : p.y;
    vec4 acc = texelFetch(src, p, 0) * weights[0];
    for (int j = 1; j <= radius; ++j) {
        acc += (tap(p, c - j, n) + tap(p, c + j, n)) * weights[j];
    }
    frag = acc;
}
