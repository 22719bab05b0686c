// One triangle covering the viewport at the far plane (depth 1): drawn after the geometry with
// depth test LEQUAL, the sky only fills the samples nothing else covered. uv as in fullscreen.vert.
out vec2 uv;
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    uv = p;
    gl_Position = vec4(p * 2.0 - 1.0, 1.0, 1.0);
}
