// Shadow catcher: the background behind the ground times the shadow ratio (shadowed / unshadowed
// light-only irradiance, luminance); alpha is the shadow's opacity 1 - ratio.
#include "lights.glsl"
in vec3 vWorld;
out vec4 fragColor;
uniform vec3 eye;
uniform bool hasBg;
uniform samplerCube bgMap;
uniform vec3 groundRest;  // sum_{k>=K} D_k(+Y): the unshadowed lights, the same on all the plane
const vec3 LUM = vec3(0.2125, 0.7154, 0.0721);
void main() {
    vec3 shadowed, full;
    gatherShadowed(vec3(0.0, 1.0, 0.0), vWorld, shadowed, full);
    float lu = dot(full + groundRest, LUM);
    float ratio = lu > 1e-12 ? dot(shadowed + groundRest, LUM) / lu : 1.0;
    vec3 bg = hasBg ? texture(bgMap, normalize(vWorld - eye)).rgb : vec3(0.0);
    fragColor = vec4(bg * ratio, 1.0 - ratio);
}
