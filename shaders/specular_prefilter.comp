// One GGX-prefiltered level (reference: nodeibl.algo.specular.prefilter_level). Per output texel:
// sum_k nol_k * textureLod(env, l_k, lod_k) / sum_k nol_k, with l_k = 2 (n.h_k) h_k - n for the
// tangent-space half vectors h_k (n = v = r) and the PDF-based source lod of each sample; the
// samples (only those with n.l > 0) and the frames (n, t, b) come from numpy, so both sides sum
// exactly the same terms and differ only by the sampler's filtering precision.
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Frames { vec4 frames[]; };   // n, t, b per texel
// hx, hy, hz, lod: a uniform block where the table fits one (MAX_SAMPLES defined; llvmpipe reads it as
// constants, ~8 % faster a pass, the same sums), else a storage buffer
#ifdef MAX_SAMPLES
layout(std140) uniform Samples { vec4 samples[MAX_SAMPLES]; };
#else
layout(std430, binding = 1) readonly buffer Samples { vec4 samples[]; };
#endif
layout(std430, binding = 2) writeonly buffer Result { vec4 result[]; };
uniform samplerCube env;
uniform int count;
uniform int nsamples;
uniform float inv_total;
void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(count)) return;
    vec3 n = frames[3u * i].xyz;
    vec3 t = frames[3u * i + 1u].xyz;
    vec3 b = frames[3u * i + 2u].xyz;
    vec3 acc = vec3(0.0);
    for (int k = 0; k < nsamples; ++k) {
        vec4 s = samples[k];
        vec3 h = s.x * t + s.y * b + s.z * n;
        vec3 l = 2.0 * s.z * h - n;
        float nol = 2.0 * s.z * s.z - 1.0;
        acc += nol * textureLod(env, l, s.w).rgb;
    }
    result[i] = vec4(acc * inv_total, 1.0);
}
