// Median-cut lights in shadow order (the first numShadowed have a tile in the shadow atlas) and the
// diffuse split of nodeibl/algo/material.py: E = max(irr - sum_K D_k, 0) + sum_K V_k D_k.
// Uniform blocks, not storage buffers: llvmpipe reads them as constants, several times faster.
#define MAX_LIGHTS 1024
#define MAX_SHADOWED 256
layout(std140) uniform LightBlock {
    vec4 lightDir[MAX_LIGHTS];    // xyz: unit direction toward the light
    vec4 lightColor[MAX_LIGHTS];  // rgb: sum of L * d(omega) of the region it stands for
};
layout(std140) uniform ShadowBlock {
    mat4 lightShadow[MAX_SHADOWED];  // world -> [0,1]^3 light space of its shadow map
    vec4 lightTile[MAX_SHADOWED];    // xy: atlas uv of the tile's corner, zw: tile size in atlas uv
};
uniform int numLights;
uniform int numShadowed;
uniform sampler2DShadow shadowAtlas;
uniform float shadowNormalOffset;  // world units along the normal
uniform float shadowBias;          // light-space depth units
uniform float tileMargin;          // half a shadow texel, in tile uv

const float INV_PI = 0.31830988618379067;

float lightVisibility(int k, vec3 P, vec3 Ng) {
    vec4 q = lightShadow[k] * vec4(P + Ng * shadowNormalOffset, 1.0);
    if (q.x < 0.0 || q.x > 1.0 || q.y < 0.0 || q.y > 1.0 || q.z < 0.0) return 1.0;
    vec4 tile = lightTile[k];
    vec2 uv = tile.xy + clamp(q.xy, vec2(tileMargin), vec2(1.0 - tileMargin)) * tile.zw;
    return texture(shadowAtlas, vec3(uv, min(q.z, 1.0) - shadowBias));
}

// shadowed = sum_{k<K} V_k D_k, full = sum_{k<K} D_k (E/pi units).
void gatherShadowed(vec3 N, vec3 P, out vec3 shadowed, out vec3 full) {
    shadowed = vec3(0.0);
    full = vec3(0.0);
    for (int k = 0; k < numShadowed; ++k) {
        float ndl = dot(N, lightDir[k].xyz);
        if (ndl <= 0.0) continue;
        vec3 d = lightColor[k].rgb * (ndl * INV_PI);
        full += d;
        shadowed += d * lightVisibility(k, P, N);
    }
}

// rest = sum_{k>=K} D_k: the unshadowed lights (only needed without an irradiance cube).
vec3 gatherRest(vec3 N) {
    vec3 rest = vec3(0.0);
    for (int k = numShadowed; k < numLights; ++k) {
        rest += lightColor[k].rgb * (max(dot(N, lightDir[k].xyz), 0.0) * INV_PI);
    }
    return rest;
}
