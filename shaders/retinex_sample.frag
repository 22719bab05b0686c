// Regular subsample (every `stride`-th texel) the Retinex percentiles are estimated on.
uniform sampler2D src;
uniform int stride;
out vec4 frag;
void main() {
    frag = texelFetch(src, ivec2(gl_FragCoord.xy) * stride, 0);
}
