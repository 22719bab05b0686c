// Exposure then display encoding (reference: tonemap.display). TRANSFORM 0 linear, 1 sRGB, 2 gamma.
#include "color.glsl"
uniform sampler2D src;
uniform float exposure_scale;
uniform float inv_gamma;
uniform int clamp_output;
out vec4 frag;
void main() {
    vec3 x = texelFetch(src, ivec2(gl_FragCoord.xy), 0).rgb * exposure_scale;
#if TRANSFORM == 1
    x = srgb_encode(x);
#elif TRANSFORM == 2
    x = gamma_encode(x, inv_gamma);
#endif
    if (clamp_output != 0) x = clamp(x, 0.0, 1.0);
    frag = vec4(x, 0.0);
}
