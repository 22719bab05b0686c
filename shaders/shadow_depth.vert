// Depth-only pass into one light's tile of the shadow atlas.
layout(location = 0) in vec3 in_position;
uniform mat4 lightViewProj;
invariant gl_Position;  // the depth pre-pass and the shading pass must agree exactly
void main() { gl_Position = lightViewProj * vec4(in_position, 1.0); }
