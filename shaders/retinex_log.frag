// Rahman multiscale Retinex exponent: sum_n w_n (log I - k log(I * G_n)) per channel, each surround
// G_n a blurred pyramid level upsampled bilinearly (reference: nodeibl.algo.tonemap.retinex_log).
#include "image_common.glsl"
uniform sampler2D src;
uniform sampler2D blurs[SCALES];
uniform float level_scale[SCALES];
uniform float wn[SCALES];
uniform float k;
uniform float eps;
out vec4 frag;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 log_i = log(max(texelFetch(src, p, 0).rgb, vec3(eps)));
    vec3 acc = vec3(0.0);
    for (int i = 0; i < SCALES; ++i) {
        vec3 s = bilinear(blurs[i], level_coord(p, level_scale[i])).rgb;
        acc += wn[i] * (log_i - k * log(max(s, vec3(eps))));
    }
    frag = vec4(acc, 0.0);
}
