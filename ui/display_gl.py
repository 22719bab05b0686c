"""The viewport's GL drawing, independent of Qt: images with pan/zoom, cubes as a skybox or a
lat-long, an A/B wipe between two images, all through the display transform of `preview.display`
(exposure, gamma, channel isolation or false colour, sRGB).

It draws into whatever framebuffer is bound, so the QOpenGLWidget uses it on Qt's framebuffer and
the tests use it on an offscreen one to compare against the numpy reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import moderngl
import numpy as np

from nodeibl.algo.camera import OrbitCamera

from .preview import CHANNELS

VERT = """
#version 330 core
void main() {
    vec2 p = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));
    gl_Position = vec4(p * 2.0 - 1.0, 0.0, 1.0);
}
"""

FRAG = """
#version 330 core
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
const vec3 LUMA = vec3(0.2126, 0.7152, 0.0722);

vec3 ramp(float t) {           // the false-colour keys of preview.FALSE_COLOUR, evenly spaced
    const vec3 k[6] = vec3[6](vec3(0.0, 0.0, 0.5), vec3(0.0, 0.5, 1.0), vec3(0.0, 0.8, 0.2),
                              vec3(1.0, 1.0, 0.0), vec3(1.0, 0.4, 0.0), vec3(1.0, 1.0, 1.0));
    float u = clamp(t, 0.0, 1.0) * 5.0;
    int i = min(int(floor(u)), 4);
    return mix(k[i], k[i + 1], u - float(i));
}

vec3 decode(vec3 v) {          // sRGB -> linear (io.images.srgb_to_linear)
    v = clamp(v, 0.0, 1.0);
    return mix(pow((v + 0.055) / 1.055, vec3(2.4)), v / 12.92, vec3(lessThanEqual(v, vec3(0.04045))));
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
    x = clamp(x, 0.0, 1.0);
    vec3 lo = 12.92 * x;
    vec3 hi = 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055;
    return mix(hi, lo, vec3(lessThanEqual(x, vec3(0.0031308))));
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
"""


@dataclass
class ViewParams:
    """What to draw and how: shared by the GL and raster viewports."""

    exposure: float = 0.0
    gamma: float = 1.0
    channel: str = "rgb"  # one of preview.CHANNELS
    false_colour: bool = False
    wipe: float | None = None  # image x (pixels) where B starts, None: no wipe
    scale: float = 1.0
    offset: tuple[float, float] = (0.0, 0.0)
    look_yaw: float = 0.0
    look_pitch: float = 0.0
    fov: float = 75.0


def cam_to_world(yaw: float, pitch: float) -> np.ndarray:
    """Rotation from camera to world for a skybox look direction (the orbit camera's convention)."""
    view = OrbitCamera(yaw=yaw, pitch=pitch, distance=1.0).view()
    return np.ascontiguousarray(view[:3, :3].T, np.float32)


def _address(a: np.ndarray) -> int:
    return int(a.__array_interface__["data"][0])


def _rgba_base(rgb: np.ndarray, alpha: np.ndarray | None) -> np.ndarray | None:
    """The contiguous float32 (H, W, 4) array whose [..., :3] is `rgb` and [..., 3] is `alpha`, if
    they are such views (checked by address and strides, no pass over the pixels), else None."""
    if alpha is None or rgb.ndim != 3 or alpha.ndim != 2:
        return None
    h, w = rgb.shape[:2]
    strides = (16 * w, 16, 4)
    ok = (rgb.dtype == np.float32 and alpha.dtype == np.float32 and rgb.shape == (h, w, 3)
          and alpha.shape == (h, w) and rgb.strides == strides and alpha.strides == strides[:2]
          and _address(alpha) == _address(rgb) + 12)
    return np.lib.stride_tricks.as_strided(rgb, (h, w, 4), strides, writeable=False) if ok else None


class DisplayRenderer:
    """Owns the program and textures on one moderngl context."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.prog = ctx.program(vertex_shader=VERT, fragment_shader=FRAG)
        self.vao = ctx.vertex_array(self.prog, [])
        self.tex: moderngl.Texture | None = None
        self.tex_b: moderngl.Texture | None = None
        self.cube_b: moderngl.TextureCube | None = None
        self.cube: moderngl.TextureCube | None = None
        self.mode = -1
        self.size = (1, 1)
        self.encoded = self.encoded_b = False
        self._uploaded: dict[str, tuple[tuple, tuple]] = {}  # slot -> (buffer keys, the arrays) last uploaded

    def _upload(self, tex: moderngl.Texture | None, rgb: np.ndarray, alpha: np.ndarray | None) -> moderngl.Texture:
        """A texture holding `rgb` (and `alpha`, else opaque). Why no RGBA copy when it can be
        avoided: an image's own float32 (H, W, 3|4) buffer is written as is (an RGB texture reads
        alpha 1), where packing RGBA and `tobytes` cost two 16 MB copies at 1024² on every update."""
        h, w = rgb.shape[:2]
        rgba = _rgba_base(rgb, alpha)
        if alpha is None and rgb.dtype == np.float32 and rgb.flags.c_contiguous and rgb.shape[2] == 3:
            data, comps = rgb, 3
        elif rgba is not None:
            data, comps = rgba, 4  # rgb and alpha are views of one RGBA image (Image.rgb, pixels[..., 3])
        else:
            data, comps = np.empty((h, w, 4), np.float32), 4
            data[..., :3] = rgb[:, :, :3]
            data[..., 3] = 1.0 if alpha is None else alpha
        if tex is None or tex.size != (w, h) or tex.components != comps:
            if tex is not None:
                tex.release()
            tex = self.ctx.texture((w, h), comps, dtype="f4", alignment=4)
            tex.repeat_x = tex.repeat_y = False
        tex.write(data)
        return tex

    def set_image(self, rgb: np.ndarray, alpha: np.ndarray | None = None, encoded: bool = False) -> None:
        if not self._same("a", rgb, alpha) or self.tex is None:
            self.tex = self._upload(self.tex, rgb, alpha)
        self.mode, self.size, self.encoded = 0, (rgb.shape[1], rgb.shape[0]), encoded

    def _same(self, slot: str, *arrays: np.ndarray | None) -> bool:
        """Whether `arrays` are the ones uploaded last into `slot` (and remember them). Why: while a
        slider moves A, the wipe's B is the same cached result every time; re-uploading it doubled
        the viewer's share of the latency."""
        key = tuple((_address(a), a.shape, a.strides, a.dtype.str) if a is not None else None for a in arrays)
        last = self._uploaded.get(slot)
        self._uploaded[slot] = (key, arrays)  # holding them keeps their memory from being reused
        return last is not None and last[0] == key

    def set_image_b(self, rgb: np.ndarray | None, alpha: np.ndarray | None = None, encoded: bool = False) -> None:
        """The wipe's B image (drawn over A's rectangle, whatever its own size); None: no B."""
        self.encoded_b = encoded
        if rgb is None:
            if self.tex_b is not None:
                self.tex_b.release()
            self.tex_b = None
            self._uploaded.pop("b", None)
            return
        if not self._same("b", rgb, alpha) or self.tex_b is None:
            self.tex_b = self._upload(self.tex_b, rgb, alpha)

    def _upload_cube(self, tex: moderngl.TextureCube | None, faces: np.ndarray) -> moderngl.TextureCube:
        n = faces.shape[1]
        data = np.ascontiguousarray(faces[..., :3] if faces.shape[3] >= 3 else np.repeat(faces[..., :1], 3, 3),
                                    np.float32)
        if tex is None or tex.size != (n, n):
            if tex is not None:
                tex.release()
            tex = self.ctx.texture_cube((n, n), 3, dtype="f4")
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        for f in range(6):
            tex.write(f, data[f].tobytes())
        self.ctx.enable_direct(0x884F)  # GL_TEXTURE_CUBE_MAP_SEAMLESS
        return tex

    def set_cube(self, faces: np.ndarray, latlong: bool) -> None:
        if not self._same("cube", faces) or self.cube is None:
            self.cube = self._upload_cube(self.cube, faces)
        n = faces.shape[1]
        self.mode, self.size = (2 if latlong else 1), (2 * n, n)

    def set_cube_b(self, faces: np.ndarray | None) -> None:
        """The wipe's B cube (A/B of two cubes, e.g. sh9 vs exact irradiance); None: no B."""
        if faces is None:
            if self.cube_b is not None:
                self.cube_b.release()
            self.cube_b = None
            self._uploaded.pop("cube_b", None)
            return
        if not self._same("cube_b", faces) or self.cube_b is None:
            self.cube_b = self._upload_cube(self.cube_b, faces)

    def set_cube_mode(self, latlong: bool) -> None:
        if self.mode in (1, 2):
            self.mode = 2 if latlong else 1

    def clear(self) -> None:
        self.mode = -1

    def draw(self, view_size: tuple[int, int], params: ViewParams, virtual_size: tuple[float, float] | None = None
             ) -> None:
        """Draw into the bound framebuffer (viewport = the whole `view_size`)."""
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)  # state others may have left
        self.ctx.viewport = (0, 0, view_size[0], view_size[1])
        if self.mode < 0:
            self.ctx.clear(0.16, 0.16, 0.16, 1.0)
            return
        smooth = params.scale < 3.0
        for i, tex in ((0, self.tex), (2, self.tex_b)):
            if tex is not None:
                tex.filter = (moderngl.LINEAR, moderngl.LINEAR) if smooth else (moderngl.NEAREST, moderngl.NEAREST)
                tex.use(i)
        if self.cube is not None:
            self.cube.use(1)
        if self.cube_b is not None:
            self.cube_b.use(3)
        u = self.prog
        u["img"].value = 0
        u["cube"].value = 1
        u["img_b"].value = 2
        u["cube_b"].value = 3
        u["encoded"].value = int(self.encoded and self.mode == 0)
        u["encoded_b"].value = int(self.encoded_b)
        u["gamma"].value = float(max(params.gamma, 1e-3))
        u["channel"].value = CHANNELS.index(params.channel)
        u["false_colour"].value = int(params.false_colour)
        wipe = params.wipe is not None and ((self.tex_b is not None and self.mode == 0)
                                            or (self.cube_b is not None and self.mode in (1, 2)))
        u["wipe"].value = int(wipe)
        u["wipe_x"].value = float(params.wipe or 0.0)
        u["mode"].value = self.mode
        u["view_size"].value = (float(view_size[0]), float(view_size[1]))
        u["img_size"].value = virtual_size or (float(self.size[0]), float(self.size[1]))
        u["offset"].value = (float(params.offset[0]), float(params.offset[1]))
        u["scale"].value = float(params.scale)
        u["exposure"].value = float(params.exposure)
        u["cam_to_world"].write(cam_to_world(params.look_yaw, params.look_pitch).T.tobytes())
        u["tan_half_fov"].value = math.tan(math.radians(params.fov) / 2)
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self._uploaded.clear()
        for obj in (self.tex, self.tex_b, self.cube, self.cube_b, self.vao, self.prog):
            if obj is not None:
                obj.release()
