"""Run image passes on the engine's GL context: upload, fragment pass into a float target, read back.

Why a scope object: every texture and framebuffer a computation makes is released when it ends
(or, up to KEEP_BYTES in all, left for the next scope on the thread to write over), so a long
editing session does not leak GPU memory. Conventions that keep the passes exact:
- array row 0 is texture row 0 (t = 0); a pass writes texel (x, y) from gl_FragCoord, and reading
  a target back gives row 0 first again, so nothing is ever flipped;
- textures are rgba32f, CLAMP_TO_EDGE, and shaders reflect indices into the image themselves
  (shaders/image_common.glsl): nothing outside a texture or uninitialised is ever sampled;
- reads go through a sampler object bound per unit: NEAREST by default, LINEAR where a pass asks
  for it (`filters`). Why: on llvmpipe textureLod at a texel centre costs about half of a
  texelFetch (its fetch path is the vectorised one), and one LINEAR tap replaces four fetches;
- a pass covers its whole target with one triangle, so every texel of a target is written.
- a pass may write several targets of one size (`run_multi`, one per colour output) when the
  images come from the same source texels: llvmpipe's cost is per texel read, so they are read once.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from typing import Any

import moderngl
import numpy as np

from .. import gl


def max_texture_size() -> int:
    return int(gl.gl_context().info["GL_MAX_TEXTURE_SIZE"])


KEEP_BYTES = 64 << 20
"""Textures a finished scope leaves for the next one on the same thread, at most this many bytes.
Why: allocating (and first touching) a 1024² rgba32f texture costs 4-6 ms on llvmpipe, several
times more on a loaded machine, and an editor slider drag makes the same-sized upload and target on
every move; writing into a kept one costs 1 ms. Bigger textures are released as before."""
_kept_local = threading.local()


def _kept() -> list[moderngl.Texture]:
    """This thread's kept textures, oldest first (the list belongs to this thread's GL context)."""
    ctx = gl.gl_context()
    if getattr(_kept_local, "ctx", None) is not ctx:
        _kept_local.ctx, _kept_local.textures = ctx, []
    return _kept_local.textures


def _nbytes(tex: moderngl.Texture) -> int:
    return tex.width * tex.height * tex.components * int(tex.dtype[-1])


def kept_bytes() -> int:
    """Bytes of textures kept for reuse on this thread (never above KEEP_BYTES)."""
    return sum(_nbytes(t) for t in _kept())


def is_kept(tex: moderngl.Texture) -> bool:
    return any(t is tex for t in _kept())


def release_kept() -> None:
    """Release this thread's kept textures (tests, or before a big allocation)."""
    kept = _kept()
    for t in kept:
        t.release()
    kept.clear()


class GpuPasses:
    """Owns the GL objects of one computation; use as a context manager (releases on exit)."""

    def __init__(self) -> None:
        self.ctx = gl.gl_context()
        self._textures: list[moderngl.Texture] = []
        self._fbos: dict[tuple[int, ...], moderngl.Framebuffer] = {}
        self._pool: dict[tuple[int, int], list[moderngl.Texture]] = {}
        self._limit = max_texture_size()
        self._samplers = {
            name: self.ctx.sampler(filter=(f, f), repeat_x=False, repeat_y=False)
            for name, f in (("nearest", moderngl.NEAREST), ("linear", moderngl.LINEAR))
        }

    def __enter__(self) -> GpuPasses:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()

    # ---------------------------------------------------------------------------------- textures
    def _check_size(self, w: int, h: int) -> None:
        if w < 1 or h < 1:
            raise ValueError(f"GL image size must be at least 1x1, got {w}x{h}")
        if w > self._limit or h > self._limit:
            raise ValueError(f"image {w}x{h} exceeds the GL texture limit {self._limit}")

    def _track(self, tex: moderngl.Texture) -> moderngl.Texture:
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        tex.repeat_x = False  # CLAMP_TO_EDGE
        tex.repeat_y = False
        self._textures.append(tex)
        return tex

    def upload(self, pixels: np.ndarray) -> moderngl.Texture:
        """(H, W, C<=4) array -> a float32 texture with C channels (passes read .rgb: missing colour
        channels read 0, a missing alpha reads 1). Why C channels and the array's own buffer: padding
        to RGBA on the CPU took 25 ms of a 1024^2 upload; this takes about 1.5 ms."""
        a = np.asarray(pixels, dtype=np.float32)
        if a.ndim == 2:
            a = a[:, :, None]
        h, w, c = a.shape
        if c > 4:
            raise ValueError(f"cannot upload {c} channels (at most 4)")
        self._check_size(w, h)
        data = np.ascontiguousarray(a)
        tex = self._take(w, h, c)
        if tex is not None:
            tex.write(data, alignment=1)
            return self._track(tex)
        return self._track(self.ctx.texture((w, h), c, data, dtype="f4", alignment=1))

    def _take(self, w: int, h: int, components: int) -> moderngl.Texture | None:
        """A kept texture of that size and channel count from an earlier scope, if there is one."""
        kept = _kept()
        for i in range(len(kept) - 1, -1, -1):
            t = kept[i]
            if t.size == (w, h) and t.components == components and t.dtype == "f4":
                return kept.pop(i)
        return None

    def target(self, w: int, h: int) -> moderngl.Texture:
        """An rgba32f render target (its contents are defined once a pass has covered it); reuses a
        freed one of the same size, because allocating and first touching 16 MB costs milliseconds."""
        self._check_size(w, h)
        spare = self._pool.get((w, h))
        if spare:
            return spare.pop()
        kept = self._take(w, h, 4)
        if kept is not None:
            return self._track(kept)
        return self._track(self.ctx.texture((w, h), 4, dtype="f4", alignment=1))

    def read(self, tex: moderngl.Texture, channels: int = 4, out: np.ndarray | None = None) -> np.ndarray:
        """Texture -> (H, W, channels) float32, row 0 first. Read through its framebuffer with
        glReadPixels in the wanted format: the driver drops the other channels (a texture read plus a
        numpy slice copy cost 7x more at 1024^2)."""
        w, h = tex.size
        if out is not None and (out.shape != (h, w, channels) or out.dtype != np.float32
                                or not out.flags.c_contiguous):
            raise ValueError(f"read target must be a contiguous float32 ({h}, {w}, {channels}) array")
        if tex.components != 4:  # an upload (RGB32F need not be colour-renderable): a plain texture read
            data = np.frombuffer(tex.read(alignment=1), dtype=np.float32).reshape(h, w, tex.components)
            out = np.zeros((h, w, channels), np.float32) if out is None else out
            out[...] = 0.0
            c = min(channels, tex.components)
            out[:, :, :c] = data[:, :, :c]
            return out
        if out is None:
            out = np.empty((h, w, channels), np.float32)
        self._fbo(tex).read_into(out, components=channels, alignment=1, dtype="f4")
        return out

    def _fbo(self, *texs: moderngl.Texture) -> moderngl.Framebuffer:
        key = tuple(id(t) for t in texs)
        fbo = self._fbos.get(key)
        if fbo is None:
            fbo = self.ctx.framebuffer(color_attachments=list(texs))
            self._fbos[key] = fbo
        return fbo

    # -------------------------------------------------------------------------------------- passes
    def run(self, fragment: str, size: tuple[int, int], textures: Mapping[str, Any] | None = None,
            uniforms: Mapping[str, Any] | None = None, defines: Mapping[str, object] | None = None,
            filters: Mapping[str, str] | None = None) -> moderngl.Texture:
        """Render `fragment` (a shader file in the package) into a new (w, h) target and return it.

        `textures` maps sampler names to a texture or a list of textures (a sampler array);
        `filters` maps sampler names to "linear" (default "nearest"); `uniforms` maps names to values
        (arrays are written as float32 bytes). Names the compiler optimised away are skipped.
        """
        return self.run_multi(fragment, size, 1, textures, uniforms, defines, filters)[0]

    def run_multi(self, fragment: str, size: tuple[int, int], outputs: int,
                  textures: Mapping[str, Any] | None = None, uniforms: Mapping[str, Any] | None = None,
                  defines: Mapping[str, object] | None = None,
                  filters: Mapping[str, str] | None = None) -> list[moderngl.Texture]:
        """`run` for a shader with `outputs` colour outputs (locations 0, 1, ...): one target each, all
        (w, h). Why: a pass that derives several images from the same source texels reads them once."""
        w, h = size
        outs = [self.target(w, h) for _ in range(outputs)]
        prog = gl.program("fullscreen.vert", fragment, dict(defines or {}))
        unit = 0
        for name, tex in (textures or {}).items():
            texs = list(tex) if isinstance(tex, (list, tuple)) else [tex]
            sampler = self._samplers[(filters or {}).get(name, "nearest")]
            units = []
            for t in texs:
                t.use(location=unit)
                sampler.use(location=unit)
                units.append(unit)
                unit += 1
            if name in prog:
                prog[name].value = units if isinstance(tex, (list, tuple)) else units[0]
        for name, value in (uniforms or {}).items():
            if name not in prog:
                continue
            if isinstance(value, np.ndarray):
                prog[name].write(np.ascontiguousarray(value, dtype=np.float32).tobytes())
            else:
                prog[name].value = value
        self._fbo(*outs).use()
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.ctx.scissor = None
        gl.fullscreen_quad(prog).render(mode=moderngl.TRIANGLES, vertices=3)
        return outs

    def free(self, tex: moderngl.Texture) -> None:
        """Hand an intermediate back for reuse by a later pass of this scope (never use it again). Only
        rgba32f textures are pooled: an upload has the array's channel count and is not a target."""
        if tex.components == 4 and any(t is tex for t in self._textures):
            spares = self._pool.setdefault(tex.size, [])
            if not any(t is tex for t in spares):
                spares.append(tex)

    def release(self) -> None:
        """Release every texture and framebuffer this scope made."""
        for fbo in self._fbos.values():
            fbo.release()
        self._fbos.clear()
        kept = _kept() if self._textures else []
        for tex in self._textures:  # the newest stay for the next scope, up to KEEP_BYTES
            if _nbytes(tex) <= KEEP_BYTES and not any(t is tex for t in kept):
                kept.append(tex)
            else:
                tex.release()
        total = sum(_nbytes(t) for t in kept)
        while total > KEEP_BYTES:
            old = kept.pop(0)
            total -= _nbytes(old)
            old.release()
        self._textures.clear()
        self._pool.clear()
        for sampler in self._samplers.values():
            sampler.release()
        self._samplers.clear()

    @property
    def live(self) -> int:
        """GL objects this scope still holds (tests check it drops to 0)."""
        return len(self._textures) + len(self._fbos)
