// Naka-Rushton S-curve per channel, R = I^n / (I^n + sigma^n), I = src * exposure_scale, evaluated as
// 1 / (1 + exp(n (log sigma - log I))) so huge I cannot overflow (reference: tonemap.scurve).
uniform sampler2D src;
uniform float exposure_scale;
uniform float n;
uniform float log_sigma;
out vec4 frag;
void main() {
    vec3 x = texelFetch(src, ivec2(gl_FragCoord.xy), 0).rgb * exposure_scale;
    vec3 t = clamp(n * (log_sigma - log(max(x, vec3(1e-38)))), -80.0, 80.0);
    vec3 r = 1.0 / (1.0 + exp(t));
    frag = vec4(mix(vec3(0.0), r, greaterThan(x, vec3(0.0))), 0.0);
}
