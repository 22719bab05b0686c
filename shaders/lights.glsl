// Median-cut lights in shadow order (the first numShadowed have a tile in the shadow atlas) and the
// diffuse split of nodeibl/algo/material.py: E = max(irr - sum_K D_k, 0) + sum_K V_k D_k.
// Uniform blocks, not storage buffers: llvmpipe reads them as constants, several times faster.
// llvmpipe runs both sides of every `if` (masked SIMD lanes) but real loops with uniform bounds,
// so shadowed and unshadowed lights get separate loops: only the first K ever pay for a lookup.
#extension GL_ARB_post_depth_coverage : enable
#ifdef GL_ARB_post_depth_coverage
// Depth test before shading, and gl_SampleMaskIn = the samples that passed it. With MSAA llvmpipe
// shades a 4x4 block even when every sample failed the test; light loops bounded by `shadedCount`
// then end after one masked pass, so a hidden surface costs little (no change to any visible value).
layout(early_fragment_tests) in;
layout(post_depth_coverage) in;
int shadedCount(int n) { return gl_SampleMaskIn[0] != 0 ? n : 0; }
#else
int shadedCount(int n) { return n; }
#endif

#define MAX_LIGHTS 1024
#define MAX_SHADOWED 256
layout(std140) uniform LightBlock {
    vec4 lightDir[MAX_LIGHTS];    // xyz: unit direction toward the light
    vec4 lightColor[MAX_LIGHTS];  // rgb: sum of L * d(omega) of the region it stands for
};
layout(std140) uniform ShadowBlock {
    mat4 lightShadow[MAX_SHADOWED];  // world -> (atlas u, atlas v, light depth - bias) of its tile
    vec4 lightTile[MAX_SHADOWED];    // xy, zw: lowest and highest atlas uv inside the tile (half a texel in)
};
uniform int numLights;
uniform int numShadowed;
uniform sampler2DShadow shadowAtlas;  // linear filtering: the 2x2 compare taps of the hardware PCF
uniform float shadowNormalOffset;     // world units along the normal
uniform float shadowBias;             // light-space depth units (already in lightShadow's z)
uniform float tileMargin;             // half a shadow texel in atlas uv: lightTile is that far inside the tile

const float INV_PI = 0.31830988618379067;

// 1 outside the light's tile (nothing there casts a shadow: the tile's box holds all objects) and for
// receivers nearer than the light's near plane (their depth compares below every stored one).
float shadowLookup(vec3 q, vec4 tile) {
    float v = texture(shadowAtlas, vec3(clamp(q.xy, tile.xy, tile.zw), min(q.z, 1.0 - shadowBias)));
    bvec4 outside = bvec4(lessThan(q.xy, tile.xy - tileMargin), greaterThan(q.xy, tile.zw + tileMargin));
    return any(outside) ? 1.0 : v;
}

float lightVisibility(int k, vec3 P, vec3 Ng) {
    return shadowLookup((lightShadow[k] * vec4(P + Ng * shadowNormalOffset, 1.0)).xyz, lightTile[k]);
}

// shadowed = sum_{k<K} V_k D_k, full = sum_{k<K} D_k (E/pi units).
void gatherShadowed(vec3 N, vec3 P, out vec3 shadowed, out vec3 full) {
    shadowed = vec3(0.0);
    full = vec3(0.0);
    int n = shadedCount(numShadowed);
    for (int k = 0; k < n; ++k) {
        vec3 d = lightColor[k].rgb * (max(dot(N, lightDir[k].xyz), 0.0) * INV_PI);
        full += d;
        shadowed += d * lightVisibility(k, P, N);
    }
}

// rest = sum_{k>=K} D_k: the unshadowed lights (only needed without an irradiance cube).
vec3 gatherRest(vec3 N) {
    vec3 rest = vec3(0.0);
    int n = shadedCount(numLights);
    for (int k = numShadowed; k < n; ++k) {
        rest += lightColor[k].rgb * (max(dot(N, lightDir[k].xyz), 0.0) * INV_PI);
    }
    return rest;
}
