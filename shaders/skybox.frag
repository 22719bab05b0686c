// The background cube seen through every pixel centre (the same rays as camera.ray_directions).
in vec2 uv;
out vec4 fragColor;
uniform mat3 camToWorld;
uniform vec2 tanHalf;  // (aspect / f, 1 / f)
uniform samplerCube bgMap;
void main() {
    vec2 ndc = uv * 2.0 - 1.0;
    vec3 d = normalize(camToWorld * vec3(ndc * tanHalf, -1.0));
    fragColor = vec4(texture(bgMap, d).rgb, 0.0);
}
