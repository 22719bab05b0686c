// Multiscale bloom up-sample: base + up_weight * tent(small) (HAS_BASE 0: no base), `small` being the
// level 2x coarser (size ceil(n / 2)). The tent is 3x3 bilinear taps one destination texel apart,
// weights (1 2 1)x(1 2 1)/16 (reference: nodeibl.algo.blur.tent_up); for an exact 2x ratio it
// collapses to 3x3 texels around m = p / 2 with per-axis weights (5, 10, 1)/16 for even p and
// (1, 10, 5)/16 for odd p, indices clamped (the same as clamping the bilinear coordinates).
uniform sampler2D small;
#if HAS_BASE
uniform sampler2D base;
#endif
uniform float up_weight;
out vec4 frag;

vec3 weights(int p) {
    return (p & 1) == 0 ? vec3(0.3125, 0.625, 0.0625) : vec3(0.0625, 0.625, 0.3125);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 n = textureSize(small, 0);
    ivec2 m = p >> 1;
    vec3 wx = weights(p.x);
    vec3 wy = weights(p.y);
    ivec3 xs = clamp(ivec3(m.x - 1, m.x, m.x + 1), 0, n.x - 1);
    ivec3 ys = clamp(ivec3(m.y - 1, m.y, m.y + 1), 0, n.y - 1);
    vec3 acc = vec3(0.0);
    for (int a = 0; a < 3; ++a) {
        vec3 row = wx[0] * texelFetch(small, ivec2(xs[0], ys[a]), 0).rgb
                 + wx[1] * texelFetch(small, ivec2(xs[1], ys[a]), 0).rgb
                 + wx[2] * texelFetch(small, ivec2(xs[2], ys[a]), 0).rgb;
        acc += wy[a] * row;
    }
#if HAS_BASE
    frag = vec4(texelFetch(base, p, 0).rgb + up_weight * acc, 0.0);
#else
    frag = vec4(up_weight * acc, 0.0);
#endif
}
