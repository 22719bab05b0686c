"""Numpy reference renderer: analytic spheres lit by the material model of `material.py`.

It ray-traces what RenderToFBO rasterises (exact sphere normals, exact shadow rays instead of
shadow maps, the project's seamless cube sampler), so golden images for the GL tests come from
here and never from the code under test. Pixel and camera conventions are those of `camera.py`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from ..datatypes import Cube, Lights, Object
from . import env_lights, pbr_vndf
from . import material as mat
from .camera import OrbitCamera
from .cubemap import sample_cube

GROUND_EXTENT = 20.0  # ground half size in scene radii (same as the GL renderer)


@dataclass(frozen=True)
class Sphere:
    center: tuple[float, float, float]
    radius: float
    obj: Object


def _env(cube: Cube | None, dirs: np.ndarray) -> np.ndarray:
    if cube is None:
        return np.zeros((*dirs.shape[:-1], 3))
    return sample_cube(cube.faces, dirs)[..., :3].astype(np.float64)


def _prefiltered(cube: Cube, dirs: np.ndarray, roughness: float) -> np.ndarray:
    lo, hi, t = mat.prefilter_levels(cube.roughness, cube.level_count, roughness)
    a = sample_cube(cube.level(lo), dirs)[..., :3].astype(np.float64)
    if hi == lo:
        return a
    b = sample_cube(cube.level(hi), dirs)[..., :3].astype(np.float64)
    return a * (1 - t) + b * t


@dataclass(frozen=True)
class LightSplit:
    """Lights in shadow order: the first `k` are shadowed (see material.py)."""

    directions: np.ndarray
    colors: np.ndarray
    k: int

    @staticmethod
    def make(lights: Lights | None, shadow_lights: int, shadow_rest: str = "cluster",
             has_objects: bool = True) -> LightSplit:
        if lights is None or len(lights) == 0:
            return LightSplit(np.zeros((0, 3)), np.zeros((0, 3)), 0)
        order = mat.shadow_order(lights.colors)
        d = lights.directions[order]
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        k = min(shadow_lights, len(order)) if has_objects else 0
        c = lights.colors[order]
        if shadow_rest == "nearest":
            c = mat.fold_remainder(d, c, k)
        elif shadow_rest == "cluster":
            d, c = mat.cluster_lights(d, c, k)
        return LightSplit(d, c, k)

    def gather(self, n: np.ndarray, p: np.ndarray, visibility: Callable[[np.ndarray, np.ndarray], np.ndarray]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(sum_{k<K} V_k D_k, sum_{k<K} D_k, sum_{k>=K} D_k), each (..., 3), E/pi units."""
        shadowed = np.zeros(n.shape)
        full = np.zeros(n.shape)
        rest = np.zeros(n.shape)
        for i, (d, c) in enumerate(zip(self.directions, self.colors, strict=True)):
            dk = np.maximum(n @ d, 0.0)[..., None] * c / np.pi
            if i < self.k:
                full += dk
                shadowed += dk * visibility(p, d)[..., None]
            else:
                rest += dk
        return shadowed, full, rest


def shade(obj: Object, p: np.ndarray, n: np.ndarray, i: np.ndarray, split: LightSplit,
          visibility: Callable[[np.ndarray, np.ndarray], np.ndarray],
          exit_at: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
          frag: np.ndarray | None = None) -> np.ndarray:
    """Radiance (..., 3) leaving surface points p with unit normals n (facing the eye) toward the eye
    along unit view rays i (eye -> surface). `exit_at(p, t)` gives the outward normal where the inside
    ray p + s t leaves a closed mesh: then refraction goes through both interfaces. `frag` (..., 2) are
    the points' integer window coordinates (GL's gl_FragCoord, y up), which `accurate` pbr hashes."""
    m = {**mat.DEFAULTS, **obj.material}
    albedo = np.asarray(m["albedo"], np.float64)
    cos_in = np.clip(-np.sum(i * n, axis=-1), 0.0, 1.0)
    r = mat.reflect(i, n)

    def fresnel(eta: float) -> np.ndarray:
        if m["fresnel"] == "dielectric":
            return mat.dielectric_fresnel(cos_in, eta)[..., None]
        return mat.empirical_fresnel(cos_in, m["fresnel_scale"], m["fresnel_power"])[..., None]

    two = exit_at is not None and m.get("interfaces", "two") == "two"

    def refracted(eta: float) -> np.ndarray:
        t = mat.refract(i, n, eta)
        if not two:
            return spec_at(t, r)
        tir = np.sum(t * t, axis=-1, keepdims=True) == 0
        safe = np.where(tir, -n, t)  # TIR never happens entering a denser medium; keep the maths finite
        through = mat.exit_radiance(lambda d: _env(obj.specular, d), safe, exit_at(p, safe), eta,
                                    trapped=mat.cube_mean_radiance(obj.specular.faces))
        return np.where(tir, _env(obj.specular, r), through)

    def irradiance() -> np.ndarray:
        shadowed, full, rest = split.gather(n, p, visibility)
        if obj.diffuse is not None:
            return np.maximum(_env(obj.diffuse, n) - full, 0.0) + shadowed
        return rest + shadowed

    def spec_at(d: np.ndarray, fallback: np.ndarray) -> np.ndarray:
        tir = np.sum(d * d, axis=-1, keepdims=True) == 0
        return _env(obj.specular, np.where(tir, fallback, d))

    s = obj.shader
    if s == "reflection":
        return _env(obj.specular, r)
    if s == "diffuse":
        return albedo * irradiance()
    if s == "reflect_diffuse":
        w = m["weight"]
        return albedo * irradiance() * (1 - w) + _env(obj.specular, r) * w
    if s == "refraction":
        f = fresnel(m["eta"])
        return refracted(m["eta"]) * (1 - f) + _env(obj.specular, r) * f
    if s == "fresnel_diffuse":
        f = fresnel(m["eta"])
        return albedo * irradiance() * (1 - f) + _env(obj.specular, r) * f
    if s == "chromatic_dispersion":
        refl = _env(obj.specular, r)
        out = np.empty(refl.shape)
        for c, eta in enumerate(m["eta_rgb"]):
            f = fresnel(eta)[..., 0]
            t = refracted(eta)[..., c]
            out[..., c] = t * (1 - f) + refl[..., c] * f
        return out
    if s == "pbr":
        return _pbr(obj, m, albedo, cos_in, r, irradiance, n, i, frag)
    if s == "lit":
        return _lit(m, albedo, n, p, i, split, visibility, irradiance)
    raise ValueError(f"unknown shader '{s}'")


def _pbr(obj: Object, m: dict, albedo: np.ndarray, cos_in: np.ndarray, r: np.ndarray,
         irradiance: Callable[[], np.ndarray], n: np.ndarray, i: np.ndarray,
         frag: np.ndarray | None = None) -> np.ndarray:
    rough, metal = float(m["roughness"]), float(m["metallic"])
    ndv = np.maximum(cos_in, 1e-4)[..., None]
    f0 = 0.04 * (1 - metal) + albedo * metal
    fr = f0 + (np.maximum(1 - rough, f0) - f0) * (1 - ndv) ** 5  # Schlick with roughness (Lagarde)
    kd = (1 - fr) * (1 - metal)
    ab = mat.sample_2d(mat.brdf_lut(), ndv[..., 0], np.full(ndv.shape[:-1], rough))
    count = int(m["env_lights"])
    if m.get("quality", "realtime") == "accurate":
        src = obj.specular if obj.specular is not None else obj.prefiltered
        dirs, energies, faces = env_lights.accurate_lights(mat.fis_source(src), count, rough)
        chain = mat.box_chain(faces)
        shift = None if frag is None else pbr_vndf.pixel_shift(frag[..., 0], frag[..., 1])
        spec = mat.fis_specular(chain, n, -i, f0, rough, int(m["accurate_samples"]), shift)
        return kd * albedo * irradiance() + spec + env_lights.direct(n, -i, dirs, energies, f0, rough)
    cube = obj.prefiltered if obj.prefiltered is not None else obj.specular
    rd = mat.horizon_lift(n, mat.dominant_direction(n, r, rough), rough)
    own = env_lights.residual_prefilter(cube, count, rough)
    if own is not None:
        dirs, energies, level = own
        pre = sample_cube(level, rd)[..., :3].astype(np.float64)
        spec = env_lights.direct(n, -i, dirs, energies, f0, rough)
        return kd * albedo * irradiance() + pre * (f0 * ab[..., :1] + ab[..., 1:]) + spec
    pre = _prefiltered(cube, rd, rough)
    spec = 0.0
    lights = env_lights.realtime_lights(cube, count, rough)
    if lights is not None:
        dirs, energies, consts, share = lights
        t = mat.prefilter_levels(cube.roughness, cube.level_count, rough)[2]
        pre = env_lights.take_out(pre, rd, dirs, energies, consts, t)
        spec = share * env_lights.direct(n, -i, dirs, energies, f0, rough)
    return kd * albedo * irradiance() + pre * (f0 * ab[..., :1] + ab[..., 1:]) + spec


def _lit(m: dict, albedo: np.ndarray, n: np.ndarray, p: np.ndarray, i: np.ndarray, split: LightSplit,
         visibility: Callable[[np.ndarray, np.ndarray], np.ndarray],
         irradiance: Callable[[], np.ndarray]) -> np.ndarray:
    rough, metal = float(m["roughness"]), float(m["metallic"])
    ks = 0.04 * (1 - metal) + albedo * metal
    e = mat.blinn_exponent(rough)
    norm = (e + 8.0) / (8.0 * np.pi)
    spec = np.zeros(n.shape)
    for k, (d, c) in enumerate(zip(split.directions, split.colors, strict=True)):
        ndl = np.maximum(n @ d, 0.0)
        h = d - i
        h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
        ndh = np.maximum(np.sum(n * h, axis=-1), 0.0)
        term = (norm * ndh**e * ndl)[..., None] * c
        if k < split.k:
            term = term * visibility(p, d)[..., None]
        spec += term
    return albedo * (1 - metal) * irradiance() + ks * spec


def _sphere_exit(sp: Sphere) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """Outward normal where the ray p + s t (p on the sphere, t pointing inside) leaves it: s = -2 (p - c).t."""
    c = np.asarray(sp.center, np.float64)

    def exit_at(p: np.ndarray, t: np.ndarray) -> np.ndarray:
        s = -2.0 * np.sum((p - c) * t, axis=-1, keepdims=True)
        return (p + s * t - c) / sp.radius

    return exit_at


def _hit_spheres(origins: np.ndarray, d: np.ndarray, spheres: Sequence[Sphere]) -> tuple[np.ndarray, np.ndarray]:
    """Nearest positive hit of rays (origins (...,3), directions (...,3) unit): (t, index), inf/-1 if none."""
    best = np.full(origins.shape[:-1], np.inf)
    idx = np.full(origins.shape[:-1], -1)
    for k, sp in enumerate(spheres):
        oc = origins - np.asarray(sp.center)
        b = np.sum(oc * d, axis=-1)
        c = np.sum(oc * oc, axis=-1) - sp.radius**2
        disc = b * b - c
        root = np.sqrt(np.maximum(disc, 0.0))
        t = np.where(-b - root > 1e-6, -b - root, -b + root)
        ok = (disc >= 0) & (t > 1e-6) & (t < best)
        best = np.where(ok, t, best)
        idx = np.where(ok, k, idx)
    return best, idx


def render_reference(spheres: Sequence[Sphere], camera: OrbitCamera, width: int, height: int,
                     background: Cube | None = None, lights: Lights | None = None,
                     ground: bool = False, shadow_lights: int = 16, supersample: int = 1,
                     shadow_rest: str = "cluster") -> np.ndarray:
    """(H, W, 4) float64 radiance + alpha, row 0 at the top; `supersample` n averages n x n rays a pixel."""
    split = LightSplit.make(lights, shadow_lights, shadow_rest, bool(spheres))
    lo = np.array([np.asarray(s.center) - s.radius for s in spheres]) if spheres else np.zeros((1, 3))
    hi = np.array([np.asarray(s.center) + s.radius for s in spheres]) if spheres else np.zeros((1, 3))
    bmin, bmax = lo.min(axis=0), hi.max(axis=0)
    centre, radius = (bmin + bmax) / 2, max(float(np.linalg.norm(bmax - bmin)) / 2, 1e-6)

    def visibility(p: np.ndarray, d: np.ndarray) -> np.ndarray:
        t, _ = _hit_spheres(p + d * 1e-4 * radius, np.broadcast_to(d, p.shape), spheres)
        return np.isinf(t).astype(np.float64)

    eye = camera.eye
    acc = np.zeros((height, width, 4))
    rows, cols = np.mgrid[0:height, 0:width]
    frag = np.stack([cols, height - 1 - rows], axis=-1)  # gl_FragCoord of every pixel
    offsets = (np.arange(supersample) + 0.5) / supersample
    for oy in offsets:
        for ox in offsets:
            d = camera.ray_directions(width, height, (ox, oy))
            origins = np.broadcast_to(eye, d.shape)
            rgb = _env(background, d)
            alpha = np.zeros((height, width))
            t, idx = _hit_spheres(origins, d, spheres)
            if ground and spheres:
                y0 = float(bmin[1])
                with np.errstate(divide="ignore", invalid="ignore"):
                    tg = (y0 - eye[1]) / d[..., 1]
                pg = eye + d * tg[..., None]
                inside = np.all(np.abs(pg[..., [0, 2]] - centre[[0, 2]]) <= GROUND_EXTENT * radius, axis=-1)
                hit_g = (tg > 0) & inside & (tg < t)
                if hit_g.any():
                    up = np.broadcast_to(np.array([0.0, 1.0, 0.0]), (int(hit_g.sum()), 3))
                    shadowed, full, rest = split.gather(up, pg[hit_g], visibility)
                    lum_u = (full + rest) @ mat.LUMINANCE
                    lum_s = (shadowed + rest) @ mat.LUMINANCE
                    ratio = np.minimum(np.where(lum_u > 1e-12, lum_s / np.maximum(lum_u, 1e-12), 1.0), 1.0)
                    rgb[hit_g] *= ratio[:, None]
                    alpha[hit_g] = 1.0 - ratio
            for k, sp in enumerate(spheres):
                sel = idx == k
                if not sel.any():
                    continue
                p = eye + d[sel] * t[sel][:, None]
                n = (p - np.asarray(sp.center)) / sp.radius
                rgb[sel] = shade(sp.obj, p, n, d[sel], split, visibility, _sphere_exit(sp), frag[sel])
                alpha[sel] = 1.0
            acc[..., :3] += rgb
            acc[..., 3] += alpha
    return acc / supersample**2
