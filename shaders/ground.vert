// A horizontal quad (the shadow catcher); corners come in world space.
layout(location = 0) in vec3 in_position;
uniform mat4 viewProj;
out vec3 vWorld;
void main() {
    vWorld = in_position;
    gl_Position = viewProj * vec4(in_position, 1.0);
}
