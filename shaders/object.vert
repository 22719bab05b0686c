// World-space mesh (the Mesh node bakes its transform): pass position and normal to the fragment stage.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
uniform mat4 viewProj;
out vec3 vWorld;
invariant gl_Position;  // the depth pre-pass and the shading pass must agree exactly
out vec3 vNormal;
void main() {
    vWorld = in_position;
    vNormal = in_normal;
    gl_Position = viewProj * vec4(in_position, 1.0);
}
