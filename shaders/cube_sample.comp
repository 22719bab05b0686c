// Reads a samplerCube in given directions: the GPU side of the numpy sample_cube test.
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Dirs { vec4 dirs[]; };
layout(std430, binding = 1) writeonly buffer Result { vec4 result[]; };
uniform samplerCube cube;
uniform int count;
void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= uint(count)) return;
    result[i] = textureLod(cube, dirs[i].xyz, 0.0);
}
