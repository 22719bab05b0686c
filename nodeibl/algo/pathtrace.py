"""Ground truth for RenderToFBO: the same scene path traced by Mitsuba 3 (optional extra `nodeibl[reference]`).

The scene is rebuilt from what RenderToFBO draws: world-space meshes with their vertex normals, the
orbit camera (`camera.py`), the environment cube as Mitsuba's `envmap`, and each MaterialShader
shader mapped to its physical counterpart (`bsdf_for`). Pixel values are pixel-area averages (box
reconstruction filter), so they compare with an MSAA-resolved frame.

Conventions found while measuring (issue 13): Mitsuba's envmap looks a direction up at
u = atan2(x, -z) / 2pi (u = 0.5 at +Z), v = acos(y) / pi, on a grid whose rows include both poles
(row r at v = r / (H - 1)) and whose columns wrap (column c at u = c / W). `envmap_image` samples our
cube exactly at those grid directions, so no rotation or half-pixel shift is needed. The second
bilinear lookup (Mitsuba's, on that grid) still blurs: a mirror sphere under uffizi differed from the
exact cube lookup (render_ref) by 5.1 / 2.9 / 1.9 / 1.5 % RMS at 4 / 8 / 16 / 32x the cube's size, so
the grid is 16x (2048 x 1025 for a 128 cube).

Emitters are hidden from camera rays, so alpha is coverage; the sky is composited behind from the
background cube (4x4 rays a pixel), as RenderToFBO composites it. The shadow catcher is one extra
render with a white Lambertian ground under the objects (black there: pure occluders, as the real-time
catcher, which shows shadows and no light bounced off the objects); its luminance over that of the same
ground under the open sky (E(+Y)/pi of the environment, exact, no noise) is the ground's shadow ratio
(what ground.frag approximates with shadow maps).
"""

from __future__ import annotations

import glob
import math
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..datatypes import Cube, Mesh, Object
from ..errors import InputError
from . import material as mat
from .camera import OrbitCamera, look_at
from .cubemap import face_directions, resample_cube, sample_cube, texel_solid_angles

VARIANTS = ("scalar_rgb", "llvm_ad_rgb")
INSTALL_HINT = "PathTrace needs Mitsuba 3: pip install 'nodeibl[reference]' (or pip install mitsuba)"
GROUND_EXTENT = 20.0  # ground half size in scene radii (render_gl / render_ref use the same)
MIN_ALPHA = 1e-3  # GGX alpha below which a rough BSDF is replaced by its smooth form
_LOCK = threading.Lock()  # Mitsuba's variant is process-global: one render at a time


def find_libllvm() -> str | None:
    """A libLLVM >= 16 for Dr.Jit's LLVM backend (`DRJIT_LIBLLVM_PATH` wins), or None."""
    given = os.environ.get("DRJIT_LIBLLVM_PATH")
    if given:
        return given
    pats = ("/usr/lib/llvm-*/lib/libLLVM*.so*", "/usr/lib/x86_64-linux-gnu/libLLVM*.so*",
            "/usr/lib/aarch64-linux-gnu/libLLVM*.so*", "/usr/lib64/libLLVM*.so*")
    best: tuple[int, str] | None = None
    for pat in pats:
        for path in glob.glob(pat):
            digits = "".join(ch if ch.isdigit() else " " for ch in os.path.basename(path)).split()
            major = int(digits[0]) if digits else 0
            if major >= 16 and (best is None or major > best[0]):
                best = (major, path)
    return best[1] if best else None


def mitsuba(variant: str = "scalar_rgb"):
    """The `mitsuba` module with `variant` set; a one-line InputError says how to install it if missing."""
    if variant not in VARIANTS:
        raise InputError(f"variant: must be one of {', '.join(VARIANTS)}, got '{variant}'")
    if variant.startswith("llvm") and "DRJIT_LIBLLVM_PATH" not in os.environ:
        lib = find_libllvm()
        if lib is None:
            raise InputError("variant: llvm_ad_rgb needs libLLVM >= 16 (e.g. Debian libllvm19) or "
                             "DRJIT_LIBLLVM_PATH; use scalar_rgb")
        os.environ["DRJIT_LIBLLVM_PATH"] = lib
    try:
        import mitsuba as mi
    except ImportError as e:
        raise InputError(INSTALL_HINT) from e
    try:
        mi.set_variant(variant)
    except (ImportError, AttributeError, RuntimeError) as e:
        raise InputError(f"variant: Mitsuba cannot run '{variant}' here ({e}); use scalar_rgb") from e
    return mi


def available() -> bool:
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        return False
    return True


# ------------------------------------------------------------------------------------ environment

def envmap_directions(width: int, height: int) -> np.ndarray:
    """(H, W, 3) unit directions of Mitsuba's envmap grid: row r at theta = pi r/(H-1), column c at
    u = c/W with u = atan2(x, -z)/2pi."""
    theta = np.pi * np.arange(height) / (height - 1)
    phi = 2 * np.pi * np.arange(width) / width
    st, ct = np.sin(theta)[:, None], np.cos(theta)[:, None]
    return np.stack(np.broadcast_arrays(st * np.sin(phi)[None, :], ct, -st * np.cos(phi)[None, :]), axis=-1)


def envmap_image(cube: Cube, scale: int = 16, max_width: int = 4096) -> np.ndarray:
    """The cube resampled onto Mitsuba's envmap grid, (H, W, 3) float32, W = scale x the face size."""
    w = int(min(max(64, scale * cube.size), max_width))
    h = w // 2 + 1
    rgb = sample_cube(cube.faces, envmap_directions(w, h))[..., :3]
    return np.ascontiguousarray(np.maximum(rgb, 0.0), np.float32)


def sky(cube: Cube | None, camera: OrbitCamera, width: int, height: int, n: int = 4) -> np.ndarray:
    """(H, W, 3) pixel-area average of the background seen through each pixel (n x n rays)."""
    out = np.zeros((height, width, 3))
    if cube is None:
        return out
    for oy in (np.arange(n) + 0.5) / n:
        for ox in (np.arange(n) + 0.5) / n:
            out += sample_cube(cube.faces, camera.ray_directions(width, height, (ox, oy)))[..., :3]
    return out / n**2


# ------------------------------------------------------------------------------------ materials

def _alpha(roughness: float) -> float:
    return float(roughness) ** 2


def bsdf_for(obj: Object, channel: int | None = None) -> dict:
    """Mitsuba BSDF dict of an object's shader (module table in the PathTrace node doc).

    `channel` picks eta_rgb[channel] for chromatic_dispersion (rendered once per channel)."""
    m = {**mat.DEFAULTS, **obj.material}
    albedo = [float(v) for v in m["albedo"]]
    rgb = {"type": "rgb", "value": albedo}
    s = obj.shader
    diffuse = {"type": "diffuse", "reflectance": rgb}
    mirror = {"type": "conductor", "material": "none"}
    if s == "reflection":
        return {"type": "twosided", "bsdf": mirror}
    if s == "diffuse":
        return {"type": "twosided", "bsdf": diffuse}
    if s == "reflect_diffuse":
        return {"type": "twosided", "bsdf": {"type": "blendbsdf", "weight": float(m["weight"]),
                                             "bsdf_0": diffuse, "bsdf_1": mirror}}
    if s in ("refraction", "chromatic_dispersion"):
        eta = float(m["eta"]) if s == "refraction" else float(m["eta_rgb"][channel or 0])
        return {"type": "dielectric", "int_ior": 1.0 / eta, "ext_ior": 1.0}
    if s == "fresnel_diffuse":
        return {"type": "twosided", "bsdf": {"type": "plastic", "int_ior": 1.0 / float(m["eta"]), "ext_ior": 1.0,
                                             "diffuse_reflectance": rgb, "nonlinear": False}}
    if s in ("pbr", "lit"):
        # Mitsuba's roughconductor: separable Smith G and, with material none, F = albedo. The shader's
        # height-correlated G and Schlick F differ only at grazing views (issue 13: ggx_truth.py measured
        # 1-3 % of a roughness-0.6 sphere's light; F is the same for white metals); kept, and documented.
        a = _alpha(m["roughness"])
        smooth = a < MIN_ALPHA
        plastic = ({"type": "plastic", "diffuse_reflectance": rgb, "int_ior": 1.5, "nonlinear": False} if smooth else
                   {"type": "roughplastic", "distribution": "ggx", "alpha": a, "diffuse_reflectance": rgb,
                    "int_ior": 1.5, "nonlinear": False})
        metal = ({"type": "conductor", "material": "none", "specular_reflectance": rgb} if smooth else
                 {"type": "roughconductor", "distribution": "ggx", "alpha": a, "material": "none",
                  "specular_reflectance": rgb})
        metallic = float(m["metallic"])
        inner = metal if metallic >= 1.0 else plastic if metallic <= 0.0 else {
            "type": "blendbsdf", "weight": metallic, "bsdf_0": plastic, "bsdf_1": metal}
        return {"type": "twosided", "bsdf": inner}
    raise InputError(f"unknown shader '{s}' (one of {', '.join(mat.SHADERS)})")


def mitsuba_mesh(mi, name: str, mesh: Mesh, bsdf: dict | None = None, emitter: dict | None = None):
    """A Mitsuba mesh from our world-space arrays (vertex normals kept as shading normals)."""
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf or {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0, 0, 0]}})
    if emitter is not None:
        props["emitter"] = mi.load_dict(emitter)
    out = mi.Mesh(name, len(mesh.positions), len(mesh.indices), has_vertex_normals=True, props=props)
    p = mi.traverse(out)
    p["vertex_positions"] = np.ascontiguousarray(mesh.positions, np.float32).ravel()
    p["faces"] = np.ascontiguousarray(mesh.indices, np.uint32).ravel()
    p["vertex_normals"] = np.ascontiguousarray(mesh.normals, np.float32).ravel()
    p.update()
    return out


def ground_mesh(bmin: np.ndarray, bmax: np.ndarray) -> Mesh:
    """The shadow catcher's square (two triangles facing +Y) at the objects' lowest point."""
    centre = (bmin + bmax) / 2
    e = GROUND_EXTENT * max(float(np.linalg.norm(bmax - bmin)) / 2, 1e-6)
    y = float(bmin[1])
    cx, cz = float(centre[0]), float(centre[2])
    pos = np.array([[cx - e, y, cz - e], [cx - e, y, cz + e], [cx + e, y, cz + e], [cx + e, y, cz - e]])
    return Mesh(pos, np.tile([0.0, 1.0, 0.0], (4, 1)), np.zeros((4, 2)), np.array([[0, 1, 2], [0, 2, 3]]))


def open_sky_radiance(environment: Cube | None) -> np.ndarray:
    """RGB radiance of a white Lambertian +Y plane that sees the whole upper hemisphere: E(+Y) / pi."""
    if environment is None:
        return np.zeros(3)
    faces = environment.faces[..., :3].astype(np.float64)
    if faces.shape[1] < 128:  # fine texels: the horizon's clamped cosine is then integrated closely
        faces = resample_cube(faces, 128, "bilinear")
    n = faces.shape[1]
    w = np.maximum(face_directions(n)[..., 1], 0.0) * texel_solid_angles(n)
    return np.einsum("fij,fijc->c", w, faces) / math.pi


def ground_coverage(camera: OrbitCamera, width: int, height: int, bmin: np.ndarray, bmax: np.ndarray,
                    n: int = 4) -> np.ndarray:
    """(H, W) share of each pixel's n x n rays that hit the ground square (objects ignored)."""
    centre = (bmin + bmax) / 2
    e = GROUND_EXTENT * max(float(np.linalg.norm(bmax - bmin)) / 2, 1e-6)
    eye = camera.eye
    out = np.zeros((height, width))
    for oy in (np.arange(n) + 0.5) / n:
        for ox in (np.arange(n) + 0.5) / n:
            d = camera.ray_directions(width, height, (ox, oy))
            with np.errstate(divide="ignore", invalid="ignore"):
                t = (float(bmin[1]) - eye[1]) / d[..., 1]
            p = eye + d * np.where(t > 0, t, 0.0)[..., None]
            hit = (t > 0) & np.all(np.abs(p[..., [0, 2]] - centre[[0, 2]]) <= e, axis=-1)
            out += hit
    return out / n**2


# ------------------------------------------------------------------------------------ rendering

@dataclass(frozen=True)
class TraceSettings:
    width: int = 64
    height: int = 64
    camera: OrbitCamera = OrbitCamera()
    spp: int = 64
    max_depth: int = 8
    seed: int = 0
    ground: bool = False
    variant: str = "scalar_rgb"
    passes: int = 8  # spp is split into this many renders (progress and cancellation between them)


def _sensor(mi, s: TraceSettings) -> dict:
    cam = s.camera
    view = look_at(cam.eye, np.asarray(cam.target, np.float64))
    up = view[1, :3]  # our camera's true up (handles looking straight down)
    return {"type": "perspective", "fov": float(cam.fov), "fov_axis": "y", "near_clip": 1e-3,
            "far_clip": 1e6,
            "to_world": mi.ScalarTransform4f().look_at(origin=[float(v) for v in cam.eye],
                                                       target=[float(v) for v in cam.target],
                                                       up=[float(v) for v in up]),
            "film": {"type": "hdrfilm", "width": s.width, "height": s.height, "pixel_format": "rgba",
                     "rfilter": {"type": "box"}}}


def _scene(mi, s: TraceSettings, shapes: dict, env: np.ndarray | None) -> object:
    d: dict = {"type": "scene", "sensor": _sensor(mi, s),
               "integrator": {"type": "path", "max_depth": int(s.max_depth), "rr_depth": int(s.max_depth),
                              "hide_emitters": True}}
    if env is not None:
        d["environment"] = {"type": "envmap", "bitmap": mi.Bitmap(env)}
    d.update(shapes)
    return mi.load_dict(d)


def _render(mi, scene, s: TraceSettings, spp: int, progress: Callable[[float], None], base: float,
            span: float) -> np.ndarray:
    """Mean of `passes` renders (distinct seeds) of an (H, W, 4) image; progress between them."""
    passes = max(1, min(s.passes, spp))
    acc = np.zeros((s.height, s.width, 4))
    done = 0
    for k in range(passes):
        n = spp // passes + (1 if k < spp % passes else 0)
        img = np.array(mi.render(scene, spp=n, seed=int(s.seed) * 1000003 + k), np.float64)
        acc += img * n
        done += n
        progress(base + span * done / spp)
    return acc / spp


def path_trace(objects: list[Object], background: Cube | None, environment: Cube | None, s: TraceSettings,
               progress: Callable[[float], None] | None = None) -> tuple[np.ndarray, dict]:
    """(H, W, 4) float32 linear radiance + coverage alpha (row 0 at the top) and stats.

    `environment` lights the scene (None: black); `background` is drawn behind (None: black, alpha 0)."""
    prog = progress or (lambda f: None)
    env = envmap_image(environment) if environment is not None else None
    dispersive = any(o.shader == "chromatic_dispersion" for o in objects)
    channels = (0, 1, 2) if dispersive else (None,)
    b = np.array([o.mesh.bounds for o in objects], np.float64) if objects else np.zeros((1, 2, 3))
    bmin, bmax = b[:, 0].min(axis=0), b[:, 1].max(axis=0)
    n_renders = len(channels) + (1 if s.ground and objects else 0)
    stats = {"renders": n_renders, "variant": s.variant, "spp": s.spp}
    with _LOCK:
        mi = mitsuba(s.variant)
        rgba = np.zeros((s.height, s.width, 4))
        for j, ch in enumerate(channels):
            shapes = {f"obj{k}": mitsuba_mesh(mi, f"obj{k}", o.mesh, bsdf_for(o, ch)) for k, o in enumerate(objects)}
            img = _render(mi, _scene(mi, s, shapes, env), s, s.spp, prog, j / n_renders, 1 / n_renders)
            if ch is None:
                rgba = img
            else:
                rgba[..., ch] = img[..., ch]
                rgba[..., 3] += img[..., 3] / 3
        ratio = np.ones((s.height, s.width))
        ground_alpha = np.zeros((s.height, s.width))
        if s.ground and objects:
            white = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [1.0, 1.0, 1.0]}}
            # the objects as pure occluders (black): the catcher shows their shadow, not light bounced off
            # them, as RenderToFBO's catcher does
            both = {f"obj{k}": mitsuba_mesh(mi, f"obj{k}", o.mesh) for k, o in enumerate(objects)}
            both["ground"] = mitsuba_mesh(mi, "ground", ground_mesh(bmin, bmax), white)
            base = len(channels) / n_renders
            shadowed = _render(mi, _scene(mi, s, both, env), s, s.spp, prog, base, 1 / n_renders)
            ground_alpha = ground_coverage(s.camera, s.width, s.height, bmin, bmax)
            unshadowed = open_sky_radiance(environment) @ mat.LUMINANCE  # white Lambert, nothing in the way
            # the ground's share of each pixel: what the objects (pass 1) do not cover of it
            a_obj = np.clip(rgba[..., 3], 0.0, 1.0)
            seen = np.clip(ground_alpha - a_obj, 0.0, 1.0)
            lum_s = shadowed[..., :3] @ mat.LUMINANCE  # the black objects add nothing
            lum_u = seen * unshadowed
            ok = (seen > 1e-3) & (lum_u > 1e-12)
            ratio = np.where(ok, np.clip(lum_s / np.where(ok, lum_u, 1.0), 0.0, 4.0), 1.0)
            ratio = 1.0 - seen / np.maximum(1.0 - a_obj, 1e-6) * (1.0 - ratio)
            stats["ground_pixels"] = int((ground_alpha > 0.5).sum())
    bg = sky(background, s.camera, s.width, s.height)
    a = np.clip(rgba[..., 3], 0.0, 1.0)
    out = np.empty((s.height, s.width, 4), np.float32)
    out[..., :3] = rgba[..., :3] + (1.0 - a)[..., None] * bg * ratio[..., None]
    out[..., 3] = np.clip(a + (1.0 - a) * (1.0 - ratio), 0.0, 1.0)  # light bounced off objects: ratio > 1
    stats["coverage"] = float(a.mean())
    if not np.all(np.isfinite(out)):
        bad = int((~np.isfinite(out)).any(axis=-1).sum())
        out = np.nan_to_num(out, nan=0.0, posinf=0.0, neginf=0.0)
        stats["non_finite_pixels"] = bad
    return out, stats


def spp_for_noise(target: float, measured: float, spp: int) -> int:
    """Samples needed to bring a measured relative noise down to `target` (noise ~ 1/sqrt(spp))."""
    return int(math.ceil(spp * (measured / target) ** 2))
