// Rahman multiscale Retinex: the exponent sum_n w_n (log I - k log(I * G_n)) per channel, each surround
// G_n a blurred pyramid level upsampled bilinearly (reference: nodeibl.algo.tonemap.retinex_log), then
// its display range (tonemap.retinex_finish), in one pass so the log result never goes through memory.
// MODE 0: the exponent at every `stride`-th texel (the subsample the percentiles are taken on);
// MODE 1: percentile range [lo, hi] -> [0, 1] clamped, flat_range != 0 gives mid-grey;
// MODE 2: exp of the exponent (normalize "none").
// The surrounds use one LINEAR tap each (CLAMP_TO_EDGE = the reference's clamped coordinates): the
// levels are blurred, so the sampler's fixed-point weights are far inside the tolerance.
uniform sampler2D src;
uniform sampler2D blurs[SCALES];
uniform float uv_scale[SCALES];  // 1 / 2^k: full-res uv -> the same point in level k
uniform float wn[SCALES];
uniform float k;
uniform float eps;
#if MODE == 0
uniform int stride;
#elif MODE == 1
uniform float lo;
uniform float inv_range;
uniform int flat_range;
#endif
out vec4 frag;

vec3 retinex_exponent(ivec2 p) {
    vec3 log_i = log(max(texelFetch(src, p, 0).rgb, vec3(eps)));
    vec2 c = vec2(p) + 0.5;
    vec3 acc = vec3(0.0);
    for (int i = 0; i < SCALES; ++i) {
        // texel-index coordinate (p + 0.5) / 2^k - 0.5 in a level of size n: uv = (p + 0.5) / (2^k n)
        vec2 uv = c * uv_scale[i] / vec2(textureSize(blurs[i], 0));
        vec3 s = textureLod(blurs[i], uv, 0.0).rgb;
        acc += wn[i] * (log_i - k * log(max(s, vec3(eps))));
    }
    return acc;
}

void main() {
#if MODE == 0
    frag = vec4(retinex_exponent(ivec2(gl_FragCoord.xy) * stride), 0.0);
#elif MODE == 1
    vec3 v = flat_range != 0 ? vec3(0.5) : clamp((retinex_exponent(ivec2(gl_FragCoord.xy)) - lo) * inv_range, 0.0, 1.0);
    frag = vec4(v, 0.0);
#else
    frag = vec4(exp(min(retinex_exponent(ivec2(gl_FragCoord.xy)), vec3(80.0))), 0.0);
#endif
}
