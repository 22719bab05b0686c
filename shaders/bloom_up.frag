// Multiscale bloom up-sample: base + up_weight * tent(small), the tent being 3x3 bilinear taps one
// destination texel apart, weights (1 2 1)x(1 2 1)/16, gathered as 4x4 separable weights
// (reference: nodeibl.algo.blur.tent_up).
#include "image_common.glsl"
uniform sampler2D small;
uniform sampler2D base;
uniform float up_weight;
out vec4 frag;

// 1-D weights over 4 texels from `first` of the taps at c - 0.5, c, c + 0.5 (each clamped, linear).
void tent_weights(float c, int n, out int first, out float w[4]) {
    first = int(floor(clamp(c - 0.5, 0.0, float(n - 1))));
    w = float[4](0.0, 0.0, 0.0, 0.0);
    for (int d = 0; d < 3; ++d) {
        float cc = clamp(c + 0.5 * float(d - 1), 0.0, float(n - 1));
        int i0 = int(floor(cc));
        int i1 = min(i0 + 1, n - 1);
        float t = cc - float(i0);
        float tw = d == 1 ? 0.5 : 0.25;
        w[i0 - first] += tw * (1.0 - t);
        w[i1 - first] += tw * t;
    }
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 n = textureSize(small, 0);
    vec2 c = level_coord(p, 2.0);
    int fx;
    int fy;
    float wx[4];
    float wy[4];
    tent_weights(c.x, n.x, fx, wx);
    tent_weights(c.y, n.y, fy, wy);
    vec3 acc = vec3(0.0);
    for (int a = 0; a < 4; ++a) {
        if (wy[a] == 0.0) continue;
        int y = min(fy + a, n.y - 1);
        vec3 row = vec3(0.0);
        for (int b = 0; b < 4; ++b) {
            if (wx[b] == 0.0) continue;
            row += wx[b] * texelFetch(small, ivec2(min(fx + b, n.x - 1), y), 0).rgb;
        }
        acc += wy[a] * row;
    }
    frag = vec4(texelFetch(base, p, 0).rgb + up_weight * acc, 0.0);
}
