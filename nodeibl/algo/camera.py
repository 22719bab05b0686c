"""Orbit camera: yaw/pitch/distance around a target -> view and projection matrices.

Shared by RenderToFBO, the numpy reference renderer and the GUI viewport so all three agree on
where a pixel looks. Conventions (docs/conventions.md): right-handed world, +Y up, the camera looks
down its own -Z. yaw = pitch = 0 puts the eye on +Z of the target; positive yaw turns the eye
toward +X, positive pitch lifts it. Matrices are float64, column vectors (p' = M @ p); upload the
transpose (row-major bytes) to GL as a column-major mat4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class OrbitCamera:
    """Angles in degrees, `fov` is the vertical field of view."""

    yaw: float = 0.0
    pitch: float = 0.0
    distance: float = 3.0
    fov: float = 45.0
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if not self.distance > 0:
            raise ValueError(f"camera distance must be > 0, got {self.distance}")
        if not 0 < self.fov < 180:
            raise ValueError(f"camera fov must be in (0, 180) degrees, got {self.fov}")

    @property
    def eye(self) -> np.ndarray:
        y, p = math.radians(self.yaw), math.radians(self.pitch)
        offset = np.array([math.cos(p) * math.sin(y), math.sin(p), math.cos(p) * math.cos(y)])
        return np.asarray(self.target, np.float64) + self.distance * offset

    def view(self) -> np.ndarray:
        return look_at(self.eye, np.asarray(self.target, np.float64))

    def projection(self, aspect: float, near: float, far: float) -> np.ndarray:
        return perspective(self.fov, aspect, near, far)

    def clip_range(self, center: np.ndarray, radius: float) -> tuple[float, float]:
        """Near/far planes that enclose a bounding sphere (near kept > 0 for depth precision)."""
        d = float(np.linalg.norm(np.asarray(center, np.float64) - self.eye))
        far = d + radius * 1.05 + 1e-3
        near = max(d - radius * 1.05, far * 1e-4, 1e-4)
        return near, far

    def ray_directions(self, width: int, height: int, offset: tuple[float, float] = (0.5, 0.5)) -> np.ndarray:
        """(H, W, 3) unit world directions through the pixels (at `offset` inside each: centre by
        default), row 0 at the top."""
        f = 1.0 / math.tan(math.radians(self.fov) / 2)
        aspect = width / height
        x = ((np.arange(width) + offset[0]) / width * 2 - 1) * aspect / f
        y = (1 - (np.arange(height) + offset[1]) / height * 2) / f
        cam = np.stack(np.broadcast_arrays(x[None, :], y[:, None], -np.ones((1, 1))), axis=-1)
        rot = self.view()[:3, :3].T  # camera -> world
        d = cam @ rot.T
        return d / np.linalg.norm(d, axis=-1, keepdims=True)


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """World -> camera matrix; a fallback up vector is used when looking straight up or down."""
    eye = np.asarray(eye, np.float64)
    fwd = np.asarray(target, np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    up = np.array([0.0, 1.0, 0.0]) if up is None else np.asarray(up, np.float64)
    if abs(float(fwd @ up)) > 0.999999:
        up = np.array([0.0, 0.0, -1.0 if fwd[1] > 0 else 1.0])
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    true_up = np.cross(right, fwd)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = right, true_up, -fwd
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def perspective(fov_deg: float, aspect: float, near: float, far: float) -> np.ndarray:
    """OpenGL perspective projection (clip z in [-w, w])."""
    f = 1.0 / math.tan(math.radians(fov_deg) / 2)
    m = np.zeros((4, 4))
    m[0, 0] = f / aspect
    m[1, 1] = f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def orthographic(half_width: float, half_height: float, near: float, far: float) -> np.ndarray:
    """OpenGL orthographic projection of the box [-hw, hw] x [-hh, hh] x [-far, -near] (camera space)."""
    m = np.eye(4)
    m[0, 0] = 1.0 / half_width
    m[1, 1] = 1.0 / half_height
    m[2, 2] = -2.0 / (far - near)
    m[2, 3] = -(far + near) / (far - near)
    return m


def gl_bytes(m: np.ndarray) -> bytes:
    """A float32 matrix in the column-major layout GLSL expects."""
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()
