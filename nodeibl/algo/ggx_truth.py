"""Brute-force GGX environment lighting of a unit sphere, straight from the cube (issue 13's "exact" integrator).

It integrates what PathTrace's `roughconductor` computes for a metal pbr sphere (one bounce: a convex
mirror-like surface sees only the environment) without Mitsuba, so the error of a real-time shader can be
split into the BRDF it models, its estimator and the path tracer's own noise:

    L(v) = integral L_env(l) f(v, l) (n.l) dl,  f = F D G / (4 n.v n.l)

sampled with visible normals (Heitz 2018), so the estimator of one sample is F(v.h) G / G1(v):

- `g = "separable"`: Mitsuba's G = G1(v) G1(l) (the weight is F G1(l));
- `g = "correlated"`: the height-correlated Smith G2 of object.frag / Filament (weight F G2 / G1(v)).

`fresnel = "constant"` is Mitsuba's `material = none` conductor (F = specular_reflectance = f0);
`"schlick"` is object.frag's F = f0 + (1 - f0)(1 - v.h)^5. Each pixel is the average over its area
(the sample's position in the pixel is jittered, as the path tracer's box filter does), and every pixel
gets its own Cranley-Patterson shift of one Hammersley set, so its error is noise, not a shared pattern.
"""

from __future__ import annotations

import numpy as np

from .camera import OrbitCamera
from .cubemap import sample_cube
from .specular import hammersley, tangent_frames

G_MODELS = ("separable", "correlated")
FRESNEL_MODELS = ("constant", "schlick")


def smith_g1(cos: np.ndarray, alpha: float) -> np.ndarray:
    """Smith G1 of GGX for a direction at cos to the normal: 2 / (1 + sqrt(1 + alpha^2 tan^2))."""
    c2 = np.clip(cos * cos, 1e-12, 1.0)
    return 2.0 / (1.0 + np.sqrt(1.0 + alpha * alpha * (1.0 - c2) / c2))


def smith_g2_correlated(nov: np.ndarray, nol: np.ndarray, alpha: float) -> np.ndarray:
    """Height-correlated Smith G2 = 1 / (1 + Lambda(v) + Lambda(l))."""
    def lam(c):
        c2 = np.clip(c * c, 1e-12, 1.0)
        return 0.5 * (np.sqrt(1.0 + alpha * alpha * (1.0 - c2) / c2) - 1.0)
    return 1.0 / (1.0 + lam(nov) + lam(nol))


def sample_vndf(v: np.ndarray, alpha: float, u: np.ndarray) -> np.ndarray:
    """Tangent-space GGX visible normals (Heitz 2018, "Sampling the GGX distribution of visible normals")
    for tangent-space views v (..., 3), z up, from u (..., 2) in [0, 1)."""
    vh = np.stack([alpha * v[..., 0], alpha * v[..., 1], v[..., 2]], axis=-1)
    vh /= np.linalg.norm(vh, axis=-1, keepdims=True)
    lensq = vh[..., 0] ** 2 + vh[..., 1] ** 2
    safe = lensq > 1e-14
    inv = np.where(safe, 1.0 / np.sqrt(np.where(safe, lensq, 1.0)), 0.0)
    t1 = np.stack([np.where(safe, -vh[..., 1] * inv, 1.0), np.where(safe, vh[..., 0] * inv, 0.0),
                   np.zeros_like(lensq)], axis=-1)
    t2 = np.cross(vh, t1)
    r = np.sqrt(u[..., 0])
    phi = 2.0 * np.pi * u[..., 1]
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[..., 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(0.0, 1.0 - p1 * p1)) + s * p2
    p3 = np.sqrt(np.maximum(0.0, 1.0 - p1 * p1 - p2 * p2))
    nh = p1[..., None] * t1 + p2[..., None] * t2 + p3[..., None] * vh
    h = np.stack([alpha * nh[..., 0], alpha * nh[..., 1], np.maximum(nh[..., 2], 0.0)], axis=-1)
    return h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-30)


def sphere_rays(camera: OrbitCamera, size: int, offset: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(normal, view toward the eye, hit) at the unit sphere for the rays through every pixel of a
    size x size frame at per-pixel `offset` (size, size, 2) inside the pixel."""
    eye = camera.eye
    f = 1.0 / np.tan(np.radians(camera.fov) / 2)
    x = ((np.arange(size)[None, :] + offset[..., 0]) / size * 2 - 1) / f
    y = (1 - (np.arange(size)[:, None] + offset[..., 1]) / size * 2) / f
    cam = np.stack([x, y, -np.ones_like(x)], axis=-1)
    d = cam @ camera.view()[:3, :3]
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    b = d @ eye
    disc = b * b - (eye @ eye - 1.0)
    hit = disc > 0
    t = -b - np.sqrt(np.maximum(disc, 0.0))
    p = eye + t[..., None] * d
    n = p / np.maximum(np.linalg.norm(p, axis=-1, keepdims=True), 1e-12)
    return n, -d, hit


def render_sphere(faces: np.ndarray, camera: OrbitCamera, size: int, roughness: float, f0=(1.0, 1.0, 1.0),
                  samples: int = 4096, g: str = "separable", fresnel: str = "constant", seed: int = 0
                  ) -> np.ndarray:
    """(size, size, 4) pixel-area averages of a GGX metal unit sphere (alpha = roughness^2) lit by the cube
    faces (level 0, bilinear): rgb radiance and alpha = coverage. `g` and `fresnel` pick the BRDF."""
    if g not in G_MODELS or fresnel not in FRESNEL_MODELS:
        raise ValueError(f"g must be one of {G_MODELS} and fresnel one of {FRESNEL_MODELS}")
    alpha = max(float(roughness) ** 2, 1e-4)
    f0 = np.asarray(f0, np.float64)
    rng = np.random.default_rng(seed)
    base = hammersley(samples)
    shift_h = rng.random((size, size, 2))  # Cranley-Patterson shifts: one for the half vector ...
    shift_p = rng.random((size, size, 2))  # ... and one for the position in the pixel
    perm = rng.permutation(samples)  # decorrelates the position from the half vector
    acc = np.zeros((size, size, 3))
    cover = np.zeros((size, size))
    for k in range(samples):
        n, v, hit = sphere_rays(camera, size, (base[perm[k]] + shift_p) % 1.0)
        t, b = tangent_frames(n)
        vl = np.stack([np.sum(v * t, -1), np.sum(v * b, -1), np.sum(v * n, -1)], axis=-1)
        ok = hit & (vl[..., 2] > 0)
        vl[..., 2] = np.maximum(vl[..., 2], 1e-6)
        vl /= np.linalg.norm(vl, axis=-1, keepdims=True)
        hl = sample_vndf(vl, alpha, (base[k] + shift_h) % 1.0)
        voh = np.sum(vl * hl, -1)
        ll = 2.0 * voh[..., None] * hl - vl
        ok &= ll[..., 2] > 0
        nol = np.maximum(ll[..., 2], 1e-8)
        if g == "separable":
            w = smith_g1(nol, alpha)
        else:
            w = smith_g2_correlated(vl[..., 2], nol, alpha) / smith_g1(vl[..., 2], alpha)
        fr = f0 if fresnel == "constant" else f0 + (1.0 - f0) * ((1.0 - np.clip(voh, 0, 1)) ** 5)[..., None]
        l_world = ll[..., :1] * t + ll[..., 1:2] * b + ll[..., 2:] * n
        radiance = np.zeros((size, size, 3))
        radiance[ok] = sample_cube(faces, l_world[ok])[..., :3]
        acc += np.where(ok[..., None], radiance * fr * w[..., None], 0.0)
        cover += hit
    return np.concatenate([acc / samples, (cover / samples)[..., None]], axis=-1)
