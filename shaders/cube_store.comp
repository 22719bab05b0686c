// Writes one mip level of a cube texture from texels in faces[f, row, col] order (col <-> s,
// row <-> t, as a GL cube face holds them): how specular_gl uploads the solid-angle box mips.
layout(local_size_x = 64) in;
layout(std430, binding = 0) readonly buffer Texels { vec4 texels[]; };
layout(rgba32f, binding = 0) uniform writeonly imageCube dst;
uniform int size;
void main() {
    uint i = gl_GlobalInvocationID.x;
    uint n = uint(size);
    if (i >= 6u * n * n) return;
    uint face = i / (n * n);
    uint row = (i / n) % n;
    uint col = i % n;
    imageStore(dst, ivec3(int(col), int(row), int(face)), texels[i]);
}
