// Median-cut lights in shadow order (the first numShadowed have a tile in the shadow atlas) and the
// diffuse split of nodeibl/algo/material.py: E = max(irr - sum_K D_k, 0) + sum_K V_k D_k.
struct Light {
    vec4 dir;     // xyz: unit direction toward the light
    vec4 color;   // rgb: sum of L * d(omega) of the region it stands for
    mat4 shadow;  // world -> [0,1]^3 light space of its shadow map
    vec4 tile;    // xy: atlas uv of the tile's corner, zw: tile size in atlas uv
};
layout(std430, binding = 0) readonly buffer LightBlock { Light lights[]; };
uniform int numLights;
uniform int numShadowed;
uniform sampler2DShadow shadowAtlas;
uniform float shadowNormalOffset;  // world units along the geometric normal
uniform float shadowBias;          // light-space depth units
uniform float tileMargin;          // half a shadow texel, in tile uv

const float INV_PI = 0.31830988618379067;

float lightVisibility(int k, vec3 P, vec3 Ng) {
    vec4 q = lights[k].shadow * vec4(P + Ng * shadowNormalOffset, 1.0);
    if (q.x < 0.0 || q.x > 1.0 || q.y < 0.0 || q.y > 1.0 || q.z < 0.0) return 1.0;
    vec4 tile = lights[k].tile;
    vec2 uv = tile.xy + clamp(q.xy, vec2(tileMargin), vec2(1.0 - tileMargin)) * tile.zw;
    return texture(shadowAtlas, vec3(uv, min(q.z, 1.0) - shadowBias));
}

// shadowed = sum_{k<K} V_k D_k, full = sum_{k<K} D_k, rest = sum_{k>=K} D_k (E/pi units).
void gatherLights(vec3 N, vec3 P, out vec3 shadowed, out vec3 full, out vec3 rest) {
    shadowed = vec3(0.0);
    full = vec3(0.0);
    rest = vec3(0.0);
    for (int k = 0; k < numLights; ++k) {
        float ndl = dot(N, lights[k].dir.xyz);
        if (ndl <= 0.0) continue;
        vec3 d = lights[k].color.rgb * (ndl * INV_PI);
        if (k < numShadowed) {
            full += d;
            shadowed += d * lightVisibility(k, P, N);
        } else {
            rest += d;
        }
    }
}
