// The viewer's display transform (reference: ui/preview.py `display`): exposure, then false colour or
// a channel with the viewer gamma, then sRGB; images with pan/zoom and an A/B wipe, cubes as a
// skybox or a lat-long. Drawn with fullscreen.vert; ui/display_gl.py prepends `#version 330 core`
// (Qt's viewer context is 3.3).
#include "color.glsl"
uniform int mode;              // 0 image, 1 cube as skybox, 2 cube as lat-long
uniform sampler2D img;
uniform samplerCube cube;
uniform samplerCube cube_b;    // the wipe's B when both are cubes
uniform vec2 view_size;        // framebuffer pixels
uniform vec2 img_size;         // displayed image size in image pixels
uniform vec2 offset;           // framebuffer pixel where image pixel (0, 0)'s corner lands (top-left origin)
uniform float scale;           // framebuffer pixels per image pixel
uniform float exposure;        // stops
uniform float gamma;           // viewer gamma (1: none), after exposure
uniform int channel;           // 0 rgb, 1 r, 2 g, 3 b, 4 alpha, 5 luminance
uniform int false_colour;      // 1: luminance in stops around middle grey as a colour ramp
uniform int wipe;              // 1: image B right of wipe_x
uniform float wipe_x;          // in image pixels
uniform sampler2D img_b;
uniform int encoded;           // 1: A holds display-referred sRGB values (decoded here)
uniform int encoded_b;         // the same for B
uniform mat3 cam_to_world;
uniform float tan_half_fov;
out vec4 frag;

const float PI = 3.14159265358979;

vec3 ramp(float t) {           // the false-colour keys of preview.FALSE_COLOUR, evenly spaced
    const vec3 k[6] = vec3[6](vec3(0.0, 0.0, 0.5), vec3(0.0, 0.5, 1.0), vec3(0.0, 0.8, 0.2),
                              vec3(1.0, 1.0, 0.0), vec3(1.0, 0.4, 0.0), vec3(1.0, 1.0, 1.0));
    float u = clamp(t, 0.0, 1.0) * 5.0;
    int i = min(int(floor(u)), 4);
    return mix(k[i], k[i + 1], u - float(i));
}

vec3 decode(vec3 v) {          // display-referred sRGB in [0, 1] -> linear
    return srgb_decode(clamp(v, 0.0, 1.0));
}

vec3 display(vec4 c) {
    vec3 x = c.rgb * exp2(exposure);
    if (false_colour == 1) {
        float ev = log2(max(dot(max(x, vec3(0.0)), LUMA), 1e-10) / 0.18);
        return ramp((ev + 6.0) / 12.0);
    }
    if (channel == 1) x = vec3(x.r);
    else if (channel == 2) x = vec3(x.g);
    else if (channel == 3) x = vec3(x.b);
    else if (channel == 4) x = vec3(c.a);
    else if (channel == 5) x = vec3(dot(x, LUMA));
    x = pow(max(x, vec3(0.0)), vec3(1.0 / gamma));
    return srgb_encode(clamp(x, 0.0, 1.0));
}

vec3 background(vec2 p) {
    float c = mod(floor(p.x / 12.0) + floor(p.y / 12.0), 2.0);
    return vec3(0.16 + 0.03 * c);
}

void main() {
    vec2 p = vec2(gl_FragCoord.x, view_size.y - gl_FragCoord.y);
    vec2 ip = (p - offset) / scale;
    bool right = wipe == 1 && ip.x >= wipe_x;
    bool inside = ip.x >= 0.0 && ip.y >= 0.0 && ip.x < img_size.x && ip.y < img_size.y;
    if (wipe == 1 && abs(ip.x - wipe_x) * scale < 1.0 && (inside || mode == 1)) {
        frag = vec4(1.0, 0.8, 0.2, 1.0);  // the wipe line
        return;
    }
    if (mode == 1) {
        vec2 ndc = p / view_size * 2.0 - 1.0;
        float aspect = view_size.x / view_size.y;
        vec3 d = normalize(cam_to_world * vec3(ndc.x * tan_half_fov * aspect, -ndc.y * tan_half_fov, -1.0));
        vec3 rgb = right ? texture(cube_b, d).rgb : texture(cube, d).rgb;
        frag = vec4(display(vec4(rgb, 1.0)), 1.0);
        return;
    }
    if (!inside) {
        frag = vec4(background(p), 1.0);
        return;
    }
    vec2 uv = ip / img_size;
    vec4 c;
    if (mode == 2) {
        float phi = (2.0 * uv.x - 1.0) * PI;
        float theta = uv.y * PI;
        vec3 d = vec3(sin(theta) * sin(phi), cos(theta), -sin(theta) * cos(phi));
        c = vec4(right ? texture(cube_b, d).rgb : texture(cube, d).rgb, 1.0);
    } else if (right) {
        c = texture(img_b, uv);
        if (encoded_b == 1) c.rgb = decode(c.rgb);
    } else {
        c = texture(img, uv);
        if (encoded == 1) c.rgb = decode(c.rgb);
    }
    frag = vec4(display(c), 1.0);
}
