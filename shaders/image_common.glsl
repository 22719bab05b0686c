// Shared helpers of the image passes (nodeibl/algo/gpu_image.py). Every read is at an index reflected
// or clamped into the texture, so nothing outside it is ever sampled. Reads are textureLod at texel
// centres through a NEAREST + CLAMP_TO_EDGE sampler (cheaper than texelFetch on llvmpipe, and exact).

// Half-sample symmetric reflection into [0, n) (period 2n), as nodeibl.algo.blur.mirror_index.
// Branch-free so it vectorises (integer % does not): the float floor may be one period off only at
// a period boundary, where the clamp lands on the same reflected texel (... 1 0 | 0 1 ...).
int mirror_index(int i, int n) {
    int p = 2 * n;
    int m = clamp(i - p * int(floor(float(i) / float(p))), 0, p - 1);
    return m >= n ? p - 1 - m : m;
}

// Texel i of s (nearest, exact); an index outside the texture reads the edge texel (CLAMP_TO_EDGE).
vec4 texel(sampler2D s, ivec2 i, vec2 inv_size) {
    return textureLod(s, (vec2(i) + 0.5) * inv_size, 0.0);
}

// mirror_index on texel centres: the centre (index + 0.5) that centre t reflects to, in [0, n].
float mirror_centre(float t, float n) {
    return n - abs(n - mod(t, 2.0 * n));
}

vec4 fetch_mirror(sampler2D s, ivec2 p) {
    ivec2 n = textureSize(s, 0);
    return texelFetch(s, ivec2(mirror_index(p.x, n.x), mirror_index(p.y, n.y)), 0);
}

// Texel-index coordinate in a level `scale` times coarser of output texel p's centre.
vec2 level_coord(ivec2 p, float scale) {
    return (vec2(p) + 0.5) / scale - 0.5;
}

// Bilinear read at a texel-index coordinate (clamped to the texture), as blur._lerp_axis x then y.
vec4 bilinear(sampler2D s, vec2 c) {
    ivec2 n = textureSize(s, 0);
    c = clamp(c, vec2(0.0), vec2(n - 1));
    ivec2 i0 = ivec2(floor(c));
    ivec2 i1 = min(i0 + 1, n - 1);
    vec2 t = c - vec2(i0);
    vec2 inv = 1.0 / vec2(n);
    vec4 a = mix(texel(s, i0, inv), texel(s, ivec2(i1.x, i0.y), inv), t.x);
    vec4 b = mix(texel(s, ivec2(i0.x, i1.y), inv), texel(s, i1, inv), t.x);
    return mix(a, b, t.y);
}

#include "color.glsl"
