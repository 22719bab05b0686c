// The split-sum DFG table (reference: nodeibl.algo.specular._dfg_lut): texel (col = n.v, row =
// perceptual roughness, both at texel centres) -> (scale, bias), the mean over the Hammersley
// points u of G_vis (1 - Fc) and G_vis Fc with GGX importance sampling and Smith height-correlated
// visibility; scaled back where scale + bias exceeds 1 (no energy gain), as numpy does.
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Points { vec2 points[]; };
layout(std430, binding = 1) writeonly buffer Result { vec2 result[]; };
uniform int size;
uniform int nsamples;
void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(size * size)) return;
    int row = int(i) / size;
    int col = int(i) % size;
    float rough = (float(row) + 0.5) / float(size);
    float nov = (float(col) + 0.5) / float(size);
    float alpha = rough * rough;
    float a2 = alpha * alpha;
    vec3 v = vec3(sqrt(1.0 - nov * nov), 0.0, nov);
    float scale = 0.0;
    float bias = 0.0;
    for (int k = 0; k < nsamples; ++k) {
        vec2 u = points[k];
        float cos_t = sqrt((1.0 - u.x) / (1.0 + (a2 - 1.0) * u.x));
        float sin_t = sqrt(max(0.0, 1.0 - cos_t * cos_t));
        float phi = 6.283185307179586 * u.y;
        vec3 h = vec3(sin_t * cos(phi), sin_t * sin(phi), cos_t);
        float voh = dot(v, h);
        float noh = h.z;
        float nol = 2.0 * voh * noh - nov;
        if (nol > 0.0 && voh > 0.0) {
            float gv = nol * sqrt(nov * nov * (1.0 - a2) + a2);
            float gl = nov * sqrt(nol * nol * (1.0 - a2) + a2);
            float vis = 0.5 / max(gv + gl, 1e-30);
            float g = vis * 4.0 * nol * voh / noh;
            float x = 1.0 - clamp(voh, 0.0, 1.0);
            float fc = x * x * x * x * x;
            scale += (1.0 - fc) * g;
            bias += fc * g;
        }
    }
    vec2 sb = vec2(scale, bias) / float(nsamples);
    result[i] = sb / max(sb.x + sb.y, 1.0);
}
