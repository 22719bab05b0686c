// Glare's result I + strength * (B * K - B) and the star layer B * K alone (reference:
// nodeibl.algo.glare.glare); `layer` and `bright` carry the one-texel frame of the streak passes.
#include "image_common.glsl"
uniform sampler2D src;     // the image, unpadded
uniform sampler2D bright;  // padded
uniform sampler2D layer;   // padded
uniform float strength;
layout(location = 0) out vec4 image;
layout(location = 1) out vec4 glare;

void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 k = texelFetch(layer, p + 1, 0).rgb;
    vec3 b = texelFetch(bright, p + 1, 0).rgb;
    image = vec4(texelFetch(src, p, 0).rgb + strength * (k - b), 1.0);
    glare = vec4(k, 1.0);
}
