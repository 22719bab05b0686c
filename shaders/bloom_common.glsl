// Bright passes of the two bloom methods (reference: nodeibl.algo.tonemap.bright_seed / bright_soft_knee).
uniform float threshold;
uniform float knee;
const float BRIGHT_EPS = 1e-6;

float brightness(vec3 c) { return max(c.r, max(c.g, c.b)); }

// The seed's bright pass: c * smoothstep(threshold, threshold + knee, brightness); knee 0: a step.
vec3 bright_seed(vec3 c) {
    float br = brightness(c);
    float w = knee > 0.0 ? smoothstep(threshold, threshold + knee, br) : (br > threshold ? 1.0 : 0.0);
    return c * w;
}

// Quadratic soft knee: c * max(soft, br - threshold) / br.
vec3 bright_soft_knee(vec3 c) {
    float br = brightness(c);
    float contrib;
    if (knee > 0.0) {
        float s = clamp(br - threshold + knee, 0.0, 2.0 * knee);
        s = s * s * (1.0 / (4.0 * knee));
        contrib = max(s, br - threshold);
    } else {
        contrib = max(br - threshold, 0.0);
    }
    return c * (contrib / max(br, BRIGHT_EPS));
}
