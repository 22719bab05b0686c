// Thin-lens depth of field as a gather (reference: nodeibl.algo.dof.depth_of_field).
// Textures hold the image padded by PAD texels of zeros on every side (off-image taps add nothing):
//   src   = (rgb * a, a), a = 1 / the disc area of the source's radius (a tap is one multiply-add);
//   rz    = (r, z): disc radius in pixels and linear depth (+inf: background);
//   tiles = per TILE x TILE tile: (the largest radius of a source that can reach the tile, the
//           smallest radius of any source within that reach);
//   sum_hi + sum_lo = src's inclusive prefix sums along x (float64 split into two float32s).
// A source q adds coverage clamp(reach - |q - p| + 0.5, 0, 1) times src(q), reach = r_q when q is
// in front of p, else min(r_q, r_p): sharp foreground stays sharp (no halo). Every reach is at least
// the tile's smallest radius m, so taps with |q - p| <= m - 0.5 have coverage exactly 1: each row's
// inner span is read as a difference of prefix sums and only the ring beyond it is tapped.
#include "image_common.glsl"
uniform sampler2D src;
uniform sampler2D rz;
uniform sampler2D tiles;
uniform sampler2D sum_hi;
uniform sampler2D sum_lo;
out vec4 frag;

vec2 inv;
vec2 own;

vec4 tap(vec2 centre, int dx, int dy) {
    vec2 uv = centre + vec2(dx, dy) * inv;
    vec2 q = textureLod(rz, uv, 0.0).rg;
    float reach = q.y < own.y ? q.x : min(q.x, own.x);
    float cov = clamp(reach - length(vec2(dx, dy)) + 0.5, 0.0, 1.0);
    return cov * textureLod(src, uv, 0.0);
}

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    inv = 1.0 / vec2(textureSize(src, 0));
    vec2 centre = (vec2(p + PAD) + 0.5) * inv;
    own = textureLod(rz, centre, 0.0).rg;
    vec2 t = textureLod(tiles, (vec2(p / TILE) + 0.5) / vec2(textureSize(tiles, 0)), 0.0).rg;
    int R = int(ceil(t.x));
    float lim = float(R) + 0.5;
    float lin = t.y - 0.5;  // inner radius: coverage 1 for every source
    vec4 acc = vec4(0.0);
    for (int dy = -R; dy <= R; ++dy) {
        int hw = int(floor(sqrt(max(lim * lim - float(dy * dy), 0.0))));
        int hin = lin >= abs(float(dy)) ? int(floor(sqrt(lin * lin - float(dy * dy)))) : -1;
        int start = hin + 1;
        if (hin >= 0) {
            vec2 a = centre + vec2(float(hin), float(dy)) * inv;
            vec2 b = centre + vec2(float(-hin - 1), float(dy)) * inv;
            acc += (textureLod(sum_hi, a, 0.0) - textureLod(sum_hi, b, 0.0))
                 + (textureLod(sum_lo, a, 0.0) - textureLod(sum_lo, b, 0.0));
        } else {
            acc += tap(centre, 0, dy);
            start = 1;
        }
        for (int dx = start; dx <= hw; ++dx) {
            acc += tap(centre, dx, dy) + tap(centre, -dx, dy);
        }
    }
    frag = vec4(acc.rgb / max(acc.a, 1e-30), 1.0);
}
