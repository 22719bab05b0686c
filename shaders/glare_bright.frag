// Glare's bright part B = I * max(0, 1 - threshold / Y) (reference: nodeibl.algo.glare.bright_pass),
// written with a one-texel frame of zeros: the streak passes read it through a LINEAR clamp-to-edge
// sampler, so every bilinear tap off the image reads exactly zero, as the reference's shifts do.
#include "image_common.glsl"
uniform sampler2D src;  // the image, unpadded
uniform float threshold;
out vec4 frag;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy) - 1;
    ivec2 n = textureSize(src, 0);
    if (any(lessThan(p, ivec2(0))) || any(greaterThanEqual(p, n))) {
        frag = vec4(0.0);
        return;
    }
    vec3 c = texelFetch(src, p, 0).rgb;
    float y = dot(c, LUMA);
    float k = y > threshold ? 1.0 - threshold / y : 0.0;
    frag = vec4(c * k, 0.0);
}
