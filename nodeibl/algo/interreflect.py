"""Interreflection between objects, one bounce (the seed's future work 5.2: "objects do not see each other").

For every object whose shader looks up its `specular` environment (mirror, refraction, Fresnel and
dispersion shaders; pbr without a prefiltered chain), the scene without it is rendered into a cube
map from the centre of its bounding box: six 90-degree views, the other objects shaded as usual
(with their own environment: one bounce) over the background. That cube replaces the object's
`specular` map in the final frame. Like any environment map it is exact for the centre and an
approximation elsewhere on a large object (no parallax correction).

A face camera looks along a face normal n with right = -s and up = -t (s, t the GL face axes,
docs/conventions.md): the rendered image is the GL face mirrored left-right, hence `[:, ::-1]`.
The numpy reference for this capture is `cubemap.sample_cube` of the background (no objects) and a
ray cast from the centre for the other objects' coverage (tests/test_interreflect.py).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..datatypes import Cube, Lights, Object
from . import cubemap as cm
from . import render_gl
from .camera import OrbitCamera, look_at

SPECULAR_SHADERS = ("reflection", "reflect_diffuse", "refraction", "fresnel_diffuse", "chromatic_dispersion")


@dataclass(frozen=True)
class FaceCamera(OrbitCamera):
    """A 90-degree camera at `position` looking along `forward` with image-up `up_vector`."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    forward: tuple[float, float, float] = (0.0, 0.0, -1.0)
    up_vector: tuple[float, float, float] = (0.0, 1.0, 0.0)

    @property
    def eye(self) -> np.ndarray:
        return np.asarray(self.position, np.float64)

    def view(self) -> np.ndarray:
        return look_at(self.eye, self.eye + np.asarray(self.forward, np.float64),
                       np.asarray(self.up_vector, np.float64))


def face_cameras(center: np.ndarray) -> list[FaceCamera]:
    """The six cameras of a cube capture at `center`, in GL face order."""
    cams = []
    for f in range(6):
        n, _, t = cm.face_basis(f)
        cams.append(FaceCamera(fov=90.0, position=tuple(float(v) for v in center),
                               forward=tuple(float(v) for v in n), up_vector=tuple(float(-v) for v in t)))
    return cams


def capture_cube(objects: list[Object], background: Cube | None, lights: Lights | None, center: np.ndarray,
                 size: int, fmt: str = "rgba16f", shadow_lights: int = 16) -> np.ndarray:
    """(6, size, size, 4) float32 radiance + coverage seen from `center` (GL face order)."""
    settings = render_gl.RenderSettings(width=size, height=size, samples=0, format=fmt,
                                        camera=OrbitCamera(), ground=False, shadow_lights=shadow_lights)
    with render_gl.SceneRenderer(objects, background, lights, settings) as renderer:
        return np.stack([renderer.render(cam)[:, ::-1] for cam in face_cameras(center)])


def reads_specular(obj: Object) -> bool:
    return obj.shader in SPECULAR_SHADERS or (obj.shader == "pbr" and obj.prefiltered is None)


def with_interreflections(objects: list[Object], background: Cube | None, lights: Lights | None, size: int,
                          fmt: str = "rgba16f", shadow_lights: int = 16) -> tuple[list[Object], int]:
    """The objects with each reflective one's `specular` replaced by a capture of the rest of the scene;
    also returns how many were captured. Fewer than two objects: unchanged."""
    if len(objects) < 2:
        return list(objects), 0
    out = []
    captured = 0
    for k, obj in enumerate(objects):
        if not reads_specular(obj):
            out.append(obj)
            continue
        others = objects[:k] + objects[k + 1:]
        lo, hi = obj.mesh.bounds
        faces = capture_cube(others, background, lights, (lo + hi) / 2, size, fmt, shadow_lights)
        cube = Cube(np.ascontiguousarray(faces[..., :3]), meta={"kind": "interreflection", "object": k})
        out.append(dataclasses.replace(obj, specular=cube))
        captured += 1
    return out, captured
