// One axis of a separable Gaussian with reflected borders (reference: nodeibl.algo.blur.gauss_1d).
// AXIS 0: along x, 1: along y; RADIUS (taps each side) is a compile-time constant so the loop unrolls.
// REFLECT_ONCE 1 (RADIUS <= the image's length along the axis, so every tap is at most one reflection
// away): the reflected centre is n - |n - |t||, the same value as mirror_centre's without its mod
// (a quarter of the pass on llvmpipe, which computes every tap's reflection).
#include "image_common.glsl"
uniform sampler2D src;
uniform float weights[RADIUS + 1];  // half kernel, weights[0] at the centre
out vec4 frag;

void main() {
    vec2 inv = 1.0 / vec2(textureSize(src, 0));
    vec2 uv = gl_FragCoord.xy * inv;
#if AXIS == 0
    float c = gl_FragCoord.x, n = float(textureSize(src, 0).x), step_uv = inv.x;
#define AT(t) vec2((t) * step_uv, uv.y)
#else
    float c = gl_FragCoord.y, n = float(textureSize(src, 0).y), step_uv = inv.y;
#define AT(t) vec2(uv.x, (t) * step_uv)
#endif
#if REFLECT_ONCE
#define REFLECT(t) (n - abs(n - abs(t)))
#else
#define REFLECT(t) mirror_centre(t, n)
#endif
    vec4 acc = textureLod(src, uv, 0.0) * weights[0];
    for (int j = 1; j <= RADIUS; ++j) {
        vec4 lo = textureLod(src, AT(REFLECT(c - float(j))), 0.0);
        vec4 hi = textureLod(src, AT(REFLECT(c + float(j))), 0.0);
        acc += (lo + hi) * weights[j];
    }
    frag = acc;
}
