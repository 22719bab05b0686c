// Shadow catcher: the background behind the ground times the shadow ratio (shadowed / unshadowed
// light-only irradiance, luminance); alpha is the shadow's opacity 1 - ratio. The ratio is at most 1 (clamped:
// rounding made it 1 + 2^-23 where nothing shadows, so alpha -1.2e-7, and every tone node downstream then
// took its slow, sanitising path for a render that had nothing to sanitise).
// The normal is +Y everywhere, so every unshadowed sum is one constant of the scene (computed on the
// CPU) and each shadowed light's atlas position is affine in (x, z): per pixel only the lookups remain.
#include "lights.glsl"
layout(std140) uniform GroundBlock {
    vec4 groundX[MAX_SHADOWED];     // xyz: d(atlas u, v, depth)/dx; w: the light's luminance weight lum(D_k(+Y))
    vec4 groundZ[MAX_SHADOWED];     // xyz: d(atlas u, v, depth)/dz
    vec4 groundO[MAX_SHADOWED];     // xyz: the value at x = z = 0 (receiver offset along +Y included)
    vec4 groundTile[MAX_SHADOWED];  // xy, zw: lowest and highest atlas uv inside the light's tile
};
in vec3 vWorld;
out vec4 fragColor;
uniform vec3 eye;
uniform bool hasBg;
uniform samplerCube bgMap;
uniform int groundList[MAX_SHADOWED];  // the shadowed lights whose tile this part of the ground can reach
uniform int numGround;
uniform float groundRest;      // the weights of all other lights (their visibility is 1 here)
uniform float groundInvTotal;  // 1 / (the weights of all lights)
void main() {
    float lit = groundRest;
    int n = shadedCount(numGround);
    for (int j = 0; j < n; ++j) {
        int k = groundList[j];
        vec3 q = groundO[k].xyz + vWorld.x * groundX[k].xyz + vWorld.z * groundZ[k].xyz;
        lit += groundX[k].w * shadowLookup(q, groundTile[k]);
    }
    float ratio = min(lit * groundInvTotal, 1.0);
    vec3 bg = hasBg ? texture(bgMap, normalize(vWorld - eye)).rgb : vec3(0.0);
    fragColor = vec4(bg * ratio, 1.0 - ratio);
}
