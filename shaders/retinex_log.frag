// Rahman multiscale Retinex: the exponent sum_n w_n (log I - k log(I * G_n)) per channel, each surround
// G_n a blurred pyramid level upsampled bilinearly (reference: nodeibl.algo.tonemap.retinex_log), then
// its display range (tonemap.retinex_finish), in one pass so the log result never goes through memory.
// MODE 0: the exponent at every `stride`-th texel (the subsample the percentiles are taken on);
// MODE 1: percentile range [lo, hi] -> [0, 1] clamped, flat_range != 0 gives mid-grey;
// MODE 2: exp of the exponent (normalize "none").
// EQUAL_WEIGHTS 1 (all w_n equal: f = 0, the default; eps a normal float) sums the surround logs as one
// log of the product of their mantissas (each in [0.5, 1), so the product cannot under- or overflow)
// plus the summed exponents times log 2: one log instead of SCALES, the same value to float32 rounding
// (on llvmpipe a log costs about as much as a LINEAR tap).
// The surrounds use one LINEAR tap each (CLAMP_TO_EDGE = the reference's clamped coordinates): the
// levels are blurred, so the sampler's fixed-point weights are far inside the tolerance.
uniform sampler2D src;
uniform sampler2D blurs[SCALES];
uniform float uv_scale[SCALES];  // 1 / 2^k: full-res uv -> the same point in level k
#if EQUAL_WEIGHTS
uniform float w_equal;           // the common w_n
#else
uniform float wn[SCALES];
#endif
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
#if EQUAL_WEIGHTS
    vec3 mant = vec3(1.0);
    ivec3 expo = ivec3(0);
#else
    vec3 acc = vec3(0.0);
#endif
    for (int i = 0; i < SCALES; ++i) {
        // texel-index coordinate (p + 0.5) / 2^k - 0.5 in a level of size n: uv = (p + 0.5) / (2^k n)
        vec2 uv = c * uv_scale[i] / vec2(textureSize(blurs[i], 0));
        vec3 s = max(textureLod(blurs[i], uv, 0.0).rgb, vec3(eps));
#if EQUAL_WEIGHTS
        ivec3 b = floatBitsToInt(s);  // s >= eps is a positive normal float: frexp by bit masks
        mant *= intBitsToFloat((b & 0x007fffff) | 0x3f000000);
        expo += (b >> 23) - 126;
#else
        acc += wn[i] * (log_i - k * log(s));
#endif
    }
#if EQUAL_WEIGHTS
    return log_i - k * w_equal * (log(mant) + vec3(expo) * 0.69314718);
#else
    return acc;
#endif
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
