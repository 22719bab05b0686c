// Retinex display range (reference: tonemap.retinex_finish). NORMALIZE 0: [lo, hi] -> [0, 1] clamped,
// flat != 0 gives mid-grey; NORMALIZE 1: exp of the log result.
uniform sampler2D src;
uniform float lo;
uniform float inv_range;
uniform int flat_range;
out vec4 frag;
void main() {
    vec3 r = texelFetch(src, ivec2(gl_FragCoord.xy), 0).rgb;
#if NORMALIZE == 0
    vec3 v = flat_range != 0 ? vec3(0.5) : clamp((r - lo) * inv_range, 0.0, 1.0);
#else
    vec3 v = exp(min(r, vec3(80.0)));
#endif
    frag = vec4(v, 0.0);
}
