"""Run image passes on the engine's GL context: upload, fragment pass into a float target, read back.

Why a scope object: every texture and framebuffer a computation makes is released when it ends,
so a long editing session does not leak GPU memory. Conventions that keep the passes exact:
- array row 0 is texture row 0 (t = 0); a pass writes texel (x, y) from gl_FragCoord, and reading
  a target back gives row 0 first again, so nothing is ever flipped;
- textures are rgba32f with NEAREST filtering and CLAMP_TO_EDGE, and shaders read with texelFetch
  at indices they reflect into the image themselves (shaders/image_common.glsl): nothing outside
  a texture or uninitialised is ever sampled;
- a pass covers its whole target with one triangle, so every texel of a target is written.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import moderngl
import numpy as np

from .. import gl


def max_texture_size() -> int:
    return int(gl.gl_context().info["GL_MAX_TEXTURE_SIZE"])


class GpuPasses:
    """Owns the GL objects of one computation; use as a context manager (releases on exit)."""

    def __init__(self) -> None:
        self.ctx = gl.gl_context()
        self._textures: list[moderngl.Texture] = []
        self._fbos: dict[int, moderngl.Framebuffer] = {}
        self._pool: dict[tuple[int, int], list[moderngl.Texture]] = {}
        self._limit = max_texture_size()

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
        """(H, W, C<=4) array -> rgba32f texture; missing channels are 0."""
        a = np.asarray(pixels, dtype=np.float32)
        if a.ndim == 2:
            a = a[:, :, None]
        h, w, c = a.shape
        if c > 4:
            raise ValueError(f"cannot upload {c} channels (at most 4)")
        self._check_size(w, h)
        if c < 4:
            a = np.concatenate([a, np.zeros((h, w, 4 - c), np.float32)], axis=2)
        a = np.ascontiguousarray(a)
        return self._track(self.ctx.texture((w, h), 4, a.tobytes(), dtype="f4", alignment=1))

    def target(self, w: int, h: int) -> moderngl.Texture:
        """An rgba32f render target (its contents are defined once a pass has covered it); reuses a
        freed one of the same size, because allocating and first touching 16 MB costs milliseconds."""
        self._check_size(w, h)
        spare = self._pool.get((w, h))
        if spare:
            return spare.pop()
        return self._track(self.ctx.texture((w, h), 4, dtype="f4", alignment=1))

    def read(self, tex: moderngl.Texture, channels: int = 4) -> np.ndarray:
        """Texture -> (H, W, channels) float32, row 0 first."""
        w, h = tex.size
        data = np.frombuffer(tex.read(alignment=1), dtype=np.float32).reshape(h, w, 4)
        return np.array(data[:, :, :channels])

    # -------------------------------------------------------------------------------------- passes
    def run(self, fragment: str, size: tuple[int, int], textures: Mapping[str, Any] | None = None,
            uniforms: Mapping[str, Any] | None = None, defines: Mapping[str, object] | None = None
            ) -> moderngl.Texture:
        """Render `fragment` (a shader file in the package) into a new (w, h) target and return it.

        `textures` maps sampler names to a texture or a list of textures (a sampler array);
        `uniforms` maps names to values (arrays are written as float32 bytes). Names the compiler
        optimised away are skipped.
        """
        w, h = size
        out = self.target(w, h)
        prog = gl.program("fullscreen.vert", fragment, dict(defines or {}))
        unit = 0
        for name, tex in (textures or {}).items():
            texs = list(tex) if isinstance(tex, (list, tuple)) else [tex]
            units = []
            for t in texs:
                t.use(location=unit)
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
        fbo = self._fbos.get(id(out))
        if fbo is None:
            fbo = self.ctx.framebuffer(color_attachments=[out])
            self._fbos[id(out)] = fbo
        fbo.use()
        self.ctx.disable(moderngl.BLEND | moderngl.DEPTH_TEST | moderngl.CULL_FACE)
        self.ctx.scissor = None
        gl.fullscreen_quad(prog).render(mode=moderngl.TRIANGLES, vertices=3)
        return out

    def free(self, tex: moderngl.Texture) -> None:
        """Hand an intermediate back for reuse by a later pass of this scope (never use it again)."""
        if any(t is tex for t in self._textures):
            spares = self._pool.setdefault(tex.size, [])
            if not any(t is tex for t in spares):
                spares.append(tex)

    def release(self) -> None:
        """Release every texture and framebuffer this scope made."""
        for fbo in self._fbos.values():
            fbo.release()
        self._fbos.clear()
        for tex in self._textures:
            tex.release()
        self._textures.clear()
        self._pool.clear()

    @property
    def live(self) -> int:
        """GL objects this scope still holds (tests check it drops to 0)."""
        return len(self._textures) + len(self._fbos)
