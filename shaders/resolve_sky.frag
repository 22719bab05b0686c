// MSAA resolve and skybox in one single-sample pass: the average of a pixel's samples, where a sample
// that nothing covered (depth still 1) takes the background seen through the pixel centre (the ray
// of skybox.frag) with alpha 0. The sky is then shaded once a pixel, not once a sample, and the
// multisampled colour buffer never needs a clear.
in vec2 uv;
out vec4 fragColor;
uniform sampler2DMS colorMS;
uniform sampler2DMS depthMS;
uniform int samples;
uniform bool hasBg;
uniform mat3 camToWorld;
uniform vec2 tanHalf;  // (aspect / f, 1 / f)
uniform samplerCube bgMap;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 sum = vec4(0.0);
    float sky = 0.0;
    for (int s = 0; s < samples; ++s) {
        if (texelFetch(depthMS, p, s).r == 1.0) {
            sky += 1.0;
        } else {
            sum += texelFetch(colorMS, p, s);
        }
    }
    vec2 ndc = uv * 2.0 - 1.0;
    vec3 bg = hasBg ? texture(bgMap, normalize(camToWorld * vec3(ndc * tanHalf, -1.0))).rgb : vec3(0.0);
    fragColor = (sum + vec4(bg * sky, 0.0)) / float(samples);
}
