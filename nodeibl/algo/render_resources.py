"""Scene-level inputs of the GL renderer and the GL objects it owns (render_gl.py).

`RenderSettings`, input validation and bounds are plain data; `GLResources` holds the context and every
GL object created through `keep`, so one `release()` (or leaving a `with` block) frees them all, in
reverse order, even when setting a scene up failed half way. Uploads are cached by the array's identity,
so objects sharing a cube or a mesh upload it once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from typing import TypeVar

import moderngl
import numpy as np

from .. import gl
from ..color import as_rgb
from ..datatypes import Cube, Object
from ..errors import InputError
from . import material as mat
from .camera import OrbitCamera
from .gl_owner import GLOwner

FORMATS = {"rgba16f": "f2", "rgba32f": "f4"}
R = TypeVar("R")


@dataclass(frozen=True)
class RenderSettings:
    width: int = 256
    height: int = 256
    samples: int = 4
    format: str = "rgba16f"
    camera: OrbitCamera = field(default_factory=OrbitCamera)
    ground: bool = False
    shadow_lights: int = 16
    shadow_size: int = 256
    shadow_bias: float = 0.002  # light-space depth (fraction of the scene's diameter along the light)
    shadow_rest: str = "cluster"  # lights past shadow_lights: material.cluster_lights / fold_remainder, or "unshadowed"


def scene_bounds(objects: list[Object]) -> tuple[np.ndarray, np.ndarray]:
    """(min corner, max corner) of every object's mesh; a unit box around the origin without objects."""
    if not objects:
        return -np.ones(3), np.ones(3)
    b = np.array([o.mesh.bounds for o in objects], np.float64)
    return b[:, 0].min(axis=0), b[:, 1].max(axis=0)


def validate_object(obj: Object, where: str) -> None:
    """Refuse what would crash or poison the GL draw, with a message naming the input."""
    m = obj.mesh
    if len(m.indices) == 0 or len(m.positions) == 0:
        raise InputError(f"{where}: mesh is empty (no triangles)")
    if not np.all(np.isfinite(m.positions)) or not np.all(np.isfinite(m.normals)):
        raise InputError(f"{where}: mesh has NaN or infinite vertex positions or normals")
    if obj.shader not in mat.SHADERS:
        raise InputError(f"{where}: unknown shader '{obj.shader}' (one of {', '.join(mat.SHADERS)})")
    for name in mat.NEEDS[obj.shader]:
        if getattr(obj, name) is None:
            raise InputError(f"{where}: shader '{obj.shader}' needs the '{name}' cube")
    fresnel = obj.material.get("fresnel", mat.DEFAULTS["fresnel"])
    if fresnel not in mat.FRESNEL_MODES:
        raise InputError(f"{where}: unknown fresnel mode '{fresnel}' (one of {', '.join(mat.FRESNEL_MODES)})")
    samples = obj.material.get("accurate_samples", mat.DEFAULTS["accurate_samples"])
    if not isinstance(samples, int) or not 1 <= samples <= mat.MAX_FIS_SAMPLES:
        raise InputError(f"{where}: accurate_samples must be an integer in 1..{mat.MAX_FIS_SAMPLES}, got {samples!r}")
    if obj.shader == "pbr" and obj.prefiltered is None and obj.specular is None:
        raise InputError(f"{where}: shader 'pbr' needs a 'prefiltered' (or 'specular') cube")


def inside(point: tuple[float, float, float], bounds: np.ndarray) -> bool:
    """Whether a point is in a (min, max) box (closed: on its faces counts as inside)."""
    b = np.asarray(bounds, np.float64)
    return bool(np.all(np.asarray(point) >= b[0]) and np.all(np.asarray(point) <= b[1]))


@lru_cache(maxsize=1)
def gl_brdf_lut() -> np.ndarray:
    """pbr's split-sum table (`material.brdf_lut`'s size and samples) from the GPU pass
    (`specular_gl.dfg_lut_gl`, float32 sums: within 5e-5 of the numpy table, which the numpy reference
    renderer keeps). Why: the numpy table cost a one-shot render ~0.1 s (64 rows of 1024 samples in
    float64); the pass takes ~20 ms, its program already compiled where SpecularConvolve ran on the GPU.
    Cached for the process, read-only, like the numpy table."""
    from . import specular
    from .specular_gl import dfg_lut_gl

    lut = dfg_lut_gl(64, specular.LUT_SAMPLES)
    lut.setflags(write=False)
    return lut


class GLResources(GLOwner):
    """The thread's GL context and the GL objects made for one scene (a `GLOwner`: `keep` registers one,
    `release` or the end of a `with` block frees them all, newest first), with upload caches."""

    def __init__(self) -> None:
        super().__init__()
        self.ctx = gl.gl_context()
        self._cubes: dict = {}
        self._meshes: dict[int, tuple[moderngl.Buffer, moderngl.Buffer]] = {}
        self._lut: moderngl.Texture | None = None

    def keep(self, res: R) -> R:
        """Own a GL object: it is released with the others."""
        return self.add(res)

    _keep = keep

    def _cube(self, faces: np.ndarray) -> moderngl.TextureCube:
        key = id(faces)
        if key not in self._cubes:
            f = np.ascontiguousarray(as_rgb(faces), np.float32)
            n = f.shape[1]
            tex = self._keep(self.ctx.texture_cube((n, n), 3, dtype="f4"))
            for i in range(6):
                tex.write(i, f[i].tobytes())
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._cubes[key] = tex
        return self._cubes[key]

    def _chain(self, cube: Cube, faces: np.ndarray | None = None, tag: object = None) -> moderngl.TextureCube:
        """The environment with box mips for `accurate` pbr (material.fis_source / box_chain); `faces`
        replaces its fis_source (`accurate` pbr's residual without the env lights, cached under `tag`)."""
        key = ("chain", id(cube.faces), tag)
        if key not in self._cubes:
            f = mat.fis_source(cube) if faces is None else faces
            n = f.shape[1]
            tex = self._keep(self.ctx.texture_cube((n, n), 3, dtype="f4"))
            for i in range(6):
                tex.write(i, np.ascontiguousarray(f[i]).tobytes())
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_NEAREST, moderngl.LINEAR)  # pbr_vndf.sample_levels
            self._cubes[key] = tex
        return self._cubes[key]

    def _mesh(self, obj: Object) -> tuple[moderngl.Buffer, moderngl.Buffer]:
        key = id(obj.mesh)
        if key not in self._meshes:
            m = obj.mesh
            vbo = self._keep(self.ctx.buffer(np.hstack([m.positions, m.normals]).astype(np.float32).tobytes()))
            ibo = self._keep(self.ctx.buffer(m.indices.astype(np.uint32).tobytes()))
            self._meshes[key] = (vbo, ibo)
        return self._meshes[key]

    def _brdf_lut(self) -> moderngl.Texture:
        if self._lut is None:
            lut = gl_brdf_lut()
            self._lut = self._keep(self.ctx.texture(lut.shape[1::-1], 2, lut.tobytes(), dtype="f4"))
            self._lut.repeat_x = self._lut.repeat_y = False
        return self._lut

    def release(self) -> None:
        """Free every kept GL object (newest first); safe to call twice."""
        super().release()
        self._cubes.clear()
        self._meshes.clear()
        self._lut = None
