// Linear view depth pass (RenderToFBO's `depth` output): world position -> clip, and its distance
// along the camera's forward axis.
layout(location = 0) in vec3 in_position;
uniform mat4 viewProj;
uniform mat4 view;
out float viewDepth;
void main() {
    viewDepth = -(view * vec4(in_position, 1.0)).z;
    gl_Position = viewProj * vec4(in_position, 1.0);
}
