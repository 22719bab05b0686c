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

from nodeibl.color import as_rgb
from nodeibl.gl import shader_source

from .preview import CHANNELS, cam_to_world

GLSL_VERSION = "#version 330 core\n"  # Qt's viewer context is 3.3 core (ui/canvas.py gl_available)
HALF_ABOVE_BYTES = 64 * 2**20  # a float32 texture bigger than this is stored as half float
HALF_MAX = 65504.0  # the largest finite half float: brighter texels are clamped (the readout reads the image)
HALF_BAND_ROWS = 256  # rows converted to half float per write (no full-size float16 copy)
REGION_ABOVE_BYTES = 64 * 2**20  # an image bigger than this as float32 RGBA is uploaded only where seen
REGION_MARGIN = 0.5  # the part uploaded reaches this much of the view's size past each side of it


def _viewer_program(ctx: moderngl.Context) -> moderngl.Program:
    """The viewer's program from the package shaders (shaders/viewer.frag)."""
    return ctx.program(vertex_shader=GLSL_VERSION + shader_source("fullscreen.vert"),
                       fragment_shader=GLSL_VERSION + shader_source("viewer.frag"))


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
    """Owns the program and textures on one moderngl context; a context manager (releases on exit).
    The Qt canvas keeps one for the widget's life: its objects go with Qt's context."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.prog = _viewer_program(ctx)
        self.vao = ctx.vertex_array(self.prog, [])
        self.tex: moderngl.Texture | None = None
        self.tex_b: moderngl.Texture | None = None
        self.cube_b: moderngl.TextureCube | None = None
        self.cube: moderngl.TextureCube | None = None
        self.mode = -1
        self.size = (1, 1)
        self.encoded = self.encoded_b = False
        self._uploaded: dict[str, tuple[tuple, tuple]] = {}  # slot -> (buffer keys, the arrays) last uploaded
        self._big: tuple[np.ndarray, np.ndarray | None] | None = None  # a big A, uploaded in draw() where seen
        self.region: tuple[int, int, int, int, int] | None = None  # (x0, y0, x1, y1, step) of the big A in self.tex

    def _upload(self, tex: moderngl.Texture | None, rgb: np.ndarray, alpha: np.ndarray | None) -> moderngl.Texture:
        """A texture holding `rgb` (and `alpha`, else opaque). Why no RGBA copy when it can be
        avoided: an image's own float32 (H, W, 3|4) buffer is written as is (an RGB texture reads
        alpha 1), where packing RGBA and `tobytes` cost two 16 MB copies at 1024² on every update.
        A texture over HALF_ABOVE_BYTES as float32 is half float, written in bands of rows: an 8K
        lat-long at 1:1 is 192 MiB of llvmpipe's (CPU) memory instead of 384 (11 bits of mantissa
        are far finer than the 8-bit display; values above HALF_MAX show as HALF_MAX)."""
        h, w = rgb.shape[:2]
        rgba = _rgba_base(rgb, alpha)
        comps = 3 if alpha is None and rgb.shape[2] == 3 else 4
        if h * w * comps * 4 > HALF_ABOVE_BYTES:
            return self._upload_half(tex, rgb, alpha, comps)
        if comps == 3 and rgb.dtype == np.float32 and rgb.flags.c_contiguous:
            data = rgb
        elif rgba is not None:
            data, comps = rgba, 4  # rgb and alpha are views of one RGBA image (Image.rgb, pixels[..., 3])
        else:
            data, comps = np.empty((h, w, 4), np.float32), 4
            data[..., :3] = rgb[:, :, :3]
            data[..., 3] = 1.0 if alpha is None else alpha
        tex = self._texture(tex, (w, h), comps, "f4")
        tex.write(data)
        return tex

    def _texture(self, tex: moderngl.Texture | None, size: tuple[int, int], comps: int, dtype: str
                 ) -> moderngl.Texture:
        """`tex` if it has this size, channel count and type, else a new one (the old released)."""
        if tex is None or tex.size != size or tex.components != comps or tex.dtype != dtype:
            if tex is not None:
                tex.release()
            tex = self.ctx.texture(size, comps, dtype=dtype, alignment=2 if dtype == "f2" else 4)
            tex.repeat_x = tex.repeat_y = False
        return tex

    def _upload_half(self, tex: moderngl.Texture | None, rgb: np.ndarray, alpha: np.ndarray | None,
                     comps: int) -> moderngl.Texture:
        h, w = rgb.shape[:2]
        tex = self._texture(tex, (w, h), comps, "f2")
        band = np.empty((min(HALF_BAND_ROWS, h), w, comps), np.float16)
        for y0 in range(0, h, HALF_BAND_ROWS):
            rows = min(HALF_BAND_ROWS, h - y0)
            out = band[:rows]
            out[..., :3] = np.clip(rgb[y0:y0 + rows, :, :3], -HALF_MAX, HALF_MAX)
            if comps == 4:
                out[..., 3] = 1.0 if alpha is None else alpha[y0:y0 + rows]
            tex.write(np.ascontiguousarray(out), viewport=(0, y0, w, rows))
        return tex

    def set_image(self, rgb: np.ndarray, alpha: np.ndarray | None = None, encoded: bool = False) -> None:
        """A as the texture; an image over REGION_ABOVE_BYTES is kept and uploaded by `draw` only
        where the view shows it (an 8K result at 1:1 is a few Mpx of texture, not 33)."""
        h, w = rgb.shape[:2]
        big = h * w * 16 > REGION_ABOVE_BYTES
        if not self._same("a", rgb, alpha) or (self.tex is None and not big):
            self._big, self.region = ((rgb, alpha) if big else None), None
            if not big:
                self.tex = self._upload(self.tex, rgb, alpha)
        self.mode, self.size, self.encoded = 0, (w, h), encoded

    def forget_big(self, rgb: np.ndarray | None) -> None:
        """Let go of the big A kept for `draw` unless `rgb` is it, before the next paint. Why: at 1:1
        the worker computes the next full-size result once the viewer has let go of this one."""
        if self._big is not None and self._big[0] is not rgb:
            self._big = self.region = None
            self._uploaded.pop("a", None)

    def _visible(self, view_size: tuple[int, int], params: ViewParams, k: tuple[float, float]
                 ) -> tuple[int, int, int, int, int]:
        """The big A's pixels (x0, y0, x1, y1) to hold for this view and the step between the ones
        taken (a power of two, at most the image pixels per device pixel: zoomed out, an 8K image
        needs no more texels than the view has pixels): what is seen and a margin around it (pans
        within it upload nothing), or all of it when that is most of the image."""
        w, h = self.size
        s = max(params.scale, 1e-9)
        step = 1
        while 2 * step * s * min(k) <= 1.0 + 1e-9 and 2 * step <= min(w, h):
            step *= 2
        ox, oy = params.offset
        vx0, vx1 = -ox / s / k[0], (view_size[0] - ox) / s / k[0]
        vy0, vy1 = -oy / s / k[1], (view_size[1] - oy) / s / k[1]
        mx, my = (vx1 - vx0) * REGION_MARGIN, (vy1 - vy0) * REGION_MARGIN
        x0, x1 = max(0, math.floor(vx0 - mx)), min(w, math.ceil(vx1 + mx))
        y0, y1 = max(0, math.floor(vy0 - my)), min(h, math.ceil(vy1 + my))
        if x1 <= x0 or y1 <= y0 or (x1 - x0) * (y1 - y0) > 0.5 * w * h:
            return (0, 0, w, h, step)
        seen = (max(0, math.floor(vx0)), max(0, math.floor(vy0)), min(w, math.ceil(vx1)), min(h, math.ceil(vy1)))
        r = self.region
        if (r is not None and r[4] == step and r[0] <= seen[0] and r[1] <= seen[1] and r[2] >= seen[2]
                and r[3] >= seen[3]):
            return r  # still inside what is uploaded
        return (x0, y0, x1, y1, step)

    def _big_region(self, view_size: tuple[int, int], params: ViewParams, img_size: tuple[float, float]
                    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Upload the part of the big A this view needs; the (offset, image size) to draw it with."""
        rgb, alpha = self._big
        k = (img_size[0] / self.size[0], img_size[1] / self.size[1])  # frame pixels per image pixel
        r = self._visible(view_size, params, k)
        if params.wipe is not None and self.tex_b is not None:  # B is drawn over A's whole frame
            r = (0, 0, self.size[0], self.size[1], r[4])
        if r != self.region or self.tex is None:
            x0, y0, x1, y1, step = r
            if step == 1:
                ys, xs = slice(y0, y1), slice(x0, x1)
                part, part_a = rgb[ys, xs], None if alpha is None else alpha[ys, xs]
            else:  # the middle pixel of each step x step block (what a minifying sampler reads)
                ys = np.minimum(np.arange(y0, y1, step) + step // 2, y1 - 1)
                xs = np.minimum(np.arange(x0, x1, step) + step // 2, x1 - 1)
                part = np.ascontiguousarray(rgb[ys][:, xs], np.float32)
                part_a = None if alpha is None else np.ascontiguousarray(alpha[ys][:, xs], np.float32)
            self.tex = self._upload(self.tex, part, part_a)
            self.region = r
        x0, y0, x1, y1, _step = r
        s = params.scale
        offset = (params.offset[0] + x0 * k[0] * s, params.offset[1] + y0 * k[1] * s)
        return offset, ((x1 - x0) * k[0], (y1 - y0) * k[1])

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
        data = np.ascontiguousarray(as_rgb(faces), np.float32)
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
        self._big = self.region = None

    def draw(self, view_size: tuple[int, int], params: ViewParams, virtual_size: tuple[float, float] | None = None
             ) -> None:
        """Draw into the bound framebuffer (viewport = the whole `view_size`)."""
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)  # state others may have left
        self.ctx.viewport = (0, 0, view_size[0], view_size[1])
        if self.mode < 0:
            self.ctx.clear(0.16, 0.16, 0.16, 1.0)
            return
        img_size = virtual_size or (float(self.size[0]), float(self.size[1]))
        offset = params.offset
        if self._big is not None and self.mode == 0:
            offset, img_size = self._big_region(view_size, params, img_size)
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
        u["img_size"].value = (float(img_size[0]), float(img_size[1]))
        u["offset"].value = (float(offset[0]), float(offset[1]))
        u["scale"].value = float(params.scale)
        u["exposure"].value = float(params.exposure)
        u["cam_to_world"].write(cam_to_world(params.look_yaw, params.look_pitch).T.tobytes())
        u["tan_half_fov"].value = math.tan(math.radians(params.fov) / 2)
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self._uploaded.clear()
        self._big = self.region = None
        for obj in (self.tex, self.tex_b, self.cube, self.cube_b, self.vao, self.prog):
            if obj is not None:
                obj.release()
        self.tex = self.tex_b = self.cube = self.cube_b = None

    def __enter__(self) -> DisplayRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
