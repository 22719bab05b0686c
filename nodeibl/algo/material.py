"""The material model shared by the GL renderer and its numpy reference (one definition, two backends).

Shaders (seed report 4.5.1; I = unit view ray eye->surface, N = unit normal facing the eye,
R = reflect(I, N), E(N) = diffuse irradiance in E/pi units, env = the `specular` cube):

- reflection:           env(R)
- diffuse:              albedo * E(N)                                   (world-space N, not view space)
- reflect_diffuse:      mix(albedo * E(N), env(R), weight)
- refraction:           mix(env(T), env(R), F),  T = refract(I, N, eta); on a closed mesh (interfaces =
                        two) env(T) becomes the light leaving its far side after internal bounces,
                        `exit_radiance`
- fresnel_diffuse:      mix(albedo * E(N), env(R), F)
- chromatic_dispersion: per channel c: mix(env(T_c).c, env(R).c, F_c), T_c = refract(I, N, eta_rgb.c)
- pbr:                  GGX split sum: kD * albedo * E(N) + pre(R', roughness) * (F0 * A + B), R' =
                        `dominant_direction` (R pulled toward N) lifted off the horizon
                        (`horizon_lift`), pre the residual's own level with the env lights apart
                        (env_lights.py); with
                        quality = accurate the specular term is `fis_specular` instead (per pixel,
                        visible-normal samples of the real lobe, no N = V = R assumption; pbr_vndf.py)
- lit:                  Lambert + normalised Blinn-Phong from the lights (+ irradiance ambient)

F is the seed's empirical term (equation 7) F = bias + scale * (1 + dot(I, N))^power with
bias = 1 - scale, or with `fresnel = dielectric` the exact unpolarised Fresnel reflectance for the
index ratio eta (zero for eta = 1, so a refracting object with eta = 1 vanishes).

Lights and shadows: the K strongest lights (luminance of their colour) get shadow maps. With
V_k in [0,1] the visibility of light k and D_k(N) = c_k * max(0, N.l_k) / pi its unshadowed
contribution (E/pi units), the diffuse irradiance is

    E(N) = max(irr(N) - sum_{k<K} D_k(N), 0) + sum_{k<K} V_k D_k(N)      (with an irradiance cube)
    E(N) = sum_{k>=K} D_k(N) + sum_{k<K} V_k D_k(N)                        (lights only: `lit`, ground)

so the shadowed lights' energy is taken out of the ambient once and added back times their
visibility: nothing is counted twice, and with V = 1 the unshadowed irradiance is returned.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from . import specular

SHADERS = ("reflection", "diffuse", "reflect_diffuse", "refraction", "fresnel_diffuse",
           "chromatic_dispersion", "pbr", "lit")
SEED_SHADERS = SHADERS[:6]
FRESNEL_MODES = ("empirical", "dielectric")
LUMINANCE = np.array([0.2125, 0.7154, 0.0721])  # the seed's luminance weights (section 3.2)

# Which maps a shader reads: "specular" (environment), "diffuse" (irradiance), "prefiltered".
NEEDS: dict[str, tuple[str, ...]] = {
    "reflection": ("specular",),
    "diffuse": ("diffuse",),
    "reflect_diffuse": ("specular", "diffuse"),
    "refraction": ("specular",),
    "fresnel_diffuse": ("specular", "diffuse"),
    "chromatic_dispersion": ("specular",),
    "pbr": ("diffuse",),  # plus prefiltered or specular (checked separately)
    "lit": (),  # needs lights (from the object or the render)
}

DEFAULTS: dict[str, object] = {
    "albedo": [1.0, 1.0, 1.0],
    "weight": 0.5,  # reflect_diffuse: share of the mirror term
    "fresnel_scale": 0.9,  # bias 0.1: a tenth of the mirror shows head-on, all of it at grazing
    "fresnel_power": 5.0,  # Schlick's exponent
    "fresnel": "empirical",
    "eta": 0.66,  # n_air / n_glass (1 / 1.52)
    "eta_rgb": [0.65, 0.67, 0.69],  # red bends least
    "roughness": 0.3,
    "metallic": 0.0,
    "interfaces": "two",  # refraction / dispersion on closed meshes: enter and leave (one: entry only)
    "quality": "realtime",  # pbr: realtime = split sum; accurate = per-pixel filtered importance sampling
    "accurate_samples": 48,  # pbr accurate: GGX samples a pixel (FIS_SAMPLES)
    "env_lights": 64,  # pbr: the environment's brightest regions as this many point lights (env_lights.py)
}
QUALITIES = ("realtime", "accurate")
FIS_SAMPLES = 48  # pbr `accurate`: default visible-normal samples a pixel (README "Ground truth")
MAX_FIS_SAMPLES = 1024  # object.frag's `fisU` array (a vec4 slot each: 4096 uniform components)
INTERFACES = ("two", "one")


def uses_diffuse(shader: str) -> bool:
    return shader in ("diffuse", "reflect_diffuse", "fresnel_diffuse", "pbr", "lit")


def empirical_fresnel(cos_in: np.ndarray, scale: float, power: float) -> np.ndarray:
    """Seed equation 7 with cos_in = dot(-I, N): bias + scale * (1 - cos_in)^power, bias = 1 - scale."""
    x = np.clip(1.0 - cos_in, 0.0, 1.0)
    return np.clip((1.0 - scale) + scale * x**power, 0.0, 1.0)


def dielectric_fresnel(cos_in: np.ndarray, eta: float | np.ndarray) -> np.ndarray:
    """Unpolarised Fresnel reflectance for the index ratio eta = n1/n2 (1 under total internal reflection)."""
    ci = np.clip(cos_in, 0.0, 1.0)
    sin2t = eta * eta * (1.0 - ci * ci)
    ct = np.sqrt(np.clip(1.0 - sin2t, 0.0, 1.0))
    rs = (eta * ci - ct) / np.maximum(eta * ci + ct, 1e-12)
    rp = (ci - eta * ct) / np.maximum(ci + eta * ct, 1e-12)
    return np.where(sin2t > 1.0, 1.0, 0.5 * (rs * rs + rp * rp))


def reflect(i: np.ndarray, n: np.ndarray) -> np.ndarray:
    """GLSL reflect: I - 2 dot(N, I) N."""
    return i - 2.0 * np.sum(n * i, axis=-1, keepdims=True) * n


def refract(i: np.ndarray, n: np.ndarray, eta: float) -> np.ndarray:
    """GLSL refract (zero vector under total internal reflection)."""
    d = np.sum(n * i, axis=-1, keepdims=True)
    k = 1.0 - eta * eta * (1.0 - d * d)
    t = eta * i - (eta * d + np.sqrt(np.maximum(k, 0.0))) * n
    return np.where(k < 0.0, 0.0, t)


INTERNAL_BOUNCES = 3  # object.frag's INTERNAL: internal reflections followed past the first exit
TRAPPED_HOPS = 4  # object.frag's HOPS: hits followed through the mesh's geometry (meshes but spheres)
TRAPPED_CUT = 0.05  # object.frag's TRAPPED_CUT: the share left inside below which the hops stop


def exit_radiance(env, t1: np.ndarray, n2: np.ndarray, eta: float | np.ndarray,
                  bounces: int = INTERNAL_BOUNCES, trapped: np.ndarray | None = None,
                  p2: np.ndarray | None = None, leave=None, hops: int = TRAPPED_HOPS) -> np.ndarray:
    """Second interface of a closed refracting mesh and the internal bounces after it: light arriving along
    the inside ray t1 at an exit (point p2) with outward normal n2.

    At each hit k the share (1 - F) leaves along T_k = refract(d_k, -n_k, 1/eta) and F reflects inside,
    d_{k+1} = reflect(d_k, -n_k). Without `leave` (a sphere) the mesh past the measured exit is taken as
    the sphere touching it there, on which every hit sees the same angle: n_{k+1} = n_k - 2 (n_k . d_{k+1})
    d_{k+1} (exact for a sphere). `bounces` internal reflections are followed; what is still inside after
    them leaves at the next hit (its share F^bounces). The seed model stopped after one and showed the
    inward direction env(R2) there: 44-93 % RMS against the path tracer on wells and ennis, where the rim
    (F near 1 near the critical angle) is the light of many bounces.
    With `leave(p, d) -> (point, outward normal)`, the next exit of the inside ray p + s d (GL: a march
    against the nearest front and back faces; any mesh but a sphere), each further hit is found through
    the mesh's geometry instead, up to `hops` of them or until less than TRAPPED_CUT is left inside: exact
    for convex meshes up to those limits, where the sphere fit is not (flat faces send light past the
    critical angle, which reflects all of it; the sphere fit left the cube at 0.95 and the dodecahedron at
    1.4 of the exact light, the hops at 0.99 and 1.06). What is left inside then, or at an exit past the
    critical angle without `leave`, shows `trapped`, the environment's mean radiance (`mean_radiance`):
    energy-conserving, where the seed's env(R2) showed the one inward direction (2.9x the path tracer's
    luminance on the icosahedron under uffizi, where R2 sees the bright ceiling; 0.73x on the cube). F is
    the exact dielectric term whatever the material's `fresnel` mode: the empirical one would jump from
    its bias to 1 at the critical angle. `env(d)` looks directions up."""
    n = np.where(np.sum(n2 * t1, axis=-1, keepdims=True) < 0, -n2, n2)
    d = np.asarray(t1, np.float64)
    if trapped is None:
        trapped = mean_radiance(env)
    trapped = np.asarray(trapped, np.float64)
    if leave is not None and p2 is not None:
        p = np.asarray(p2, np.float64)
        acc = np.zeros(d.shape[:-1] + (3,))
        w = np.ones(d.shape[:-1] + (1,))
        active = np.ones(w.shape, bool)
        for k in range(hops + 1):
            t = refract(d, -n, 1.0 / eta)
            out = active & (np.sum(t * t, axis=-1, keepdims=True) > 0)
            f = dielectric_fresnel(np.clip(np.sum(d * n, axis=-1), 0.0, 1.0), 1.0 / eta)[..., None]
            acc = acc + np.where(out, w * (1.0 - f) * env(np.where(out, t, n)), 0.0)
            w = np.where(out, w * f, w)
            d = reflect(d, -n)
            active = active & (w >= TRAPPED_CUT) & (k < hops)
            if not active.any():
                break
            q, m = leave(p, d)
            m = np.where(np.sum(m * d, axis=-1, keepdims=True) < 0, -m, m)
            p, n = np.where(active, q, p), np.where(active, m, n)
        return acc + w * trapped
    c = np.clip(np.sum(d * n, axis=-1, keepdims=True), 0.0, 1.0)
    f = dielectric_fresnel(c[..., 0], 1.0 / eta)[..., None]
    t2 = refract(d, -n, 1.0 / eta)
    tir = np.sum(t2 * t2, axis=-1, keepdims=True) == 0
    acc = np.zeros(d.shape[:-1] + (3,))
    w = np.ones(c.shape)
    for k in range(bounces + 1):
        t = refract(d, -n, 1.0 / eta)
        share = w if k == bounces else w * (1.0 - f)  # the last exit takes all that is left
        acc = acc + share * env(np.where(tir, n, t))
        w = w * f
        d = d - 2.0 * c * n
        n = n + 2.0 * c * d
    return np.where(tir, trapped, acc)


MEAN_DIRECTIONS = 4096  # Fibonacci-sphere directions of `mean_radiance`


@lru_cache(maxsize=1)
def fibonacci_sphere(n: int = MEAN_DIRECTIONS) -> np.ndarray:
    """(n, 3) directions spread evenly over the sphere (equal-area: z uniform, golden-angle azimuth)."""
    k = np.arange(n) + 0.5
    z = 1.0 - 2.0 * k / n
    r = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    a = np.pi * (3.0 - np.sqrt(5.0)) * k
    return np.stack([r * np.cos(a), r * np.sin(a), z], -1)


def cube_mean_radiance(faces: np.ndarray) -> np.ndarray:
    """`mean_radiance` of a cube exactly: its texels weighted by their solid angles (one reduction; the
    renderers use it, where sampling 4096 directions padded and copied the whole cube every render)."""
    from .cube_conventions import texel_solid_angles

    faces = np.asarray(faces)
    w = texel_solid_angles(faces.shape[1])[..., None]
    return (np.asarray(faces[..., :3], np.float64) * w).sum(axis=(0, 1, 2)) / w.sum()


def mean_radiance(env) -> np.ndarray:
    """The environment's radiance averaged over all directions (RGB): what light trapped in a glass mesh
    by total internal reflection shows (`exit_radiance`); the GL renderer uploads the same number."""
    return np.asarray(env(fibonacci_sphere()), np.float64).reshape(-1, 3).mean(axis=0)


def shadow_order(lights_colors: np.ndarray) -> np.ndarray:
    """Indices of lights, strongest first (stable, so equal lights keep their order)."""
    lum = np.asarray(lights_colors, np.float64) @ LUMINANCE
    return np.argsort(-lum, kind="stable")


SHADOW_REST = ("nearest", "cluster", "unshadowed")


def fold_remainder(directions: np.ndarray, colors: np.ndarray, k: int) -> np.ndarray:
    """Colours with every light past the first k (shadow order) added to the nearest of the first k by
    angle, and zero itself: the K shadow maps then carry all the lights' energy, each unshadowed light
    taking the visibility of its nearest shadowed neighbour (`shadow_rest = nearest`). Without it the
    remainder lit the shadows (16 of 64 median-cut lights shadowed darkened the ground 30-81 % as much as
    the path tracer)."""
    colors = np.asarray(colors, np.float64).copy()
    n = len(colors)
    if k <= 0 or k >= n:
        return colors
    d = np.asarray(directions, np.float64)
    nearest = np.argmax(d[k:] @ d[:k].T, axis=1)
    np.add.at(colors, nearest, colors[k:])
    colors[k:] = 0.0
    return colors


def cluster_lights(directions: np.ndarray, colors: np.ndarray, k: int, iterations: int = 8
                   ) -> tuple[np.ndarray, np.ndarray]:
    """(directions, colours) with the lights merged into k energy-weighted clusters on the sphere, the
    clusters first (in shadow order), the merged lights zero (`shadow_rest = cluster`).

    Spherical k-means seeded with the k strongest lights: each light joins the nearest centre by angle,
    each centre moves to its members' luminance-weighted mean direction and carries their summed colour.
    Unlike `fold_remainder`, whose k strongest lights stay where they are (a probe's few bright windows),
    the centres spread over every direction that holds energy, so low lights keep lighting under an object."""
    d = np.asarray(directions, np.float64)
    colors = np.asarray(colors, np.float64)
    n = len(colors)
    if k <= 0 or k >= n:
        return d.copy(), colors.copy()
    w = np.maximum(colors @ np.array([0.2126, 0.7152, 0.0722]), 1e-12)
    centres = d[:k].copy()
    for _ in range(iterations):
        member = np.argmax(d @ centres.T, axis=1)
        sums = np.zeros((k, 3))
        np.add.at(sums, member, d * w[:, None])
        norm = np.linalg.norm(sums, axis=1)
        moved = norm > 1e-12
        centres[moved] = sums[moved] / norm[moved, None]
    member = np.argmax(d @ centres.T, axis=1)  # every light's energy goes to its nearest final centre
    out_c = np.zeros_like(colors)
    np.add.at(out_c, member, colors)
    out_d = d.copy()
    out_d[:k] = centres
    return out_d, out_c


def prefilter_levels(roughnesses: tuple[float, ...] | list[float], n_levels: int,
                     roughness: float) -> tuple[int, int, float]:
    """(lower level, upper level, blend) of a prefiltered chain for a material roughness.

    Level roughnesses come from `Cube.roughness`; without them the levels are taken as evenly
    spaced from 0 to 1. Roughness outside the chain's range clamps to its ends.
    """
    if n_levels <= 1:
        return 0, 0, 0.0
    r = list(roughnesses) if roughnesses else [i / (n_levels - 1) for i in range(n_levels)]
    if roughness <= r[0]:
        return 0, 0, 0.0
    for i in range(n_levels - 1):
        if roughness <= r[i + 1]:
            span = r[i + 1] - r[i]
            return i, i + 1, float((roughness - r[i]) / span) if span > 0 else 0.0
    return n_levels - 1, n_levels - 1, 0.0


def dominant_direction(n: np.ndarray, r: np.ndarray, roughness: float) -> np.ndarray:
    """Where realtime pbr reads the prefiltered chain: R pulled toward N (Lagarde & de Rousiers 2014,
    "Moving Frostbite to PBR" 4.9.3, their fit with alpha = roughness^2). The chain is filtered with
    Karis's n = v = r, which weights light by r.l where the BRDF has n.l: at grazing views it counts
    light from near or below the horizon that the surface never sees (a bright window behind a metal
    sphere made its rim up to 3.5x too bright against the path tracer); the shift is the lobe's mean."""
    a = float(roughness) ** 2
    s = 1.0 - a
    f = s * (np.sqrt(s) + a)
    d = n * (1.0 - f) + r * f
    return d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)


HORIZON_LIFT = 3.0  # realtime pbr: read directions under HORIZON_LIFT x alpha of elevation are lifted
HORIZON_MIX = 0.5  # this far toward that bound (metal 0.6, with the residual's own level: pisa 8.7 -> 6.8 %,
# wells 3.0 -> 2.2, ennis 10.9 -> 10.8 % RMS; all the way or 4 x alpha: ennis 14-15 %; README "Ground truth")


def horizon_lift(n: np.ndarray, rd: np.ndarray, roughness: float) -> np.ndarray:
    """The dominant direction rd raised off the horizon (object.frag's `horizonLift`): where the chain's
    isotropic n = v = r kernel around rd reaches below the surface's horizon (elevation under
    HORIZON_LIFT x alpha), it averages light the real lobe never sees (ennis: a bright window behind the
    sphere); reading at the mean of the elevation and that bound moves the read toward the lobe's visible part."""
    hz = HORIZON_LIFT * float(roughness) ** 2
    c = np.clip(np.sum(n * rd, axis=-1, keepdims=True), -1.0, 1.0)
    el = np.arcsin(c)
    t = rd - n * c
    lt = np.linalg.norm(t, axis=-1, keepdims=True)
    e = el + HORIZON_MIX * (hz - el)
    lifted = np.cos(e) * t / np.maximum(lt, 1e-30) + np.sin(e) * n
    return np.where((el < hz) & (lt >= 1e-6), lifted, rd)


def blinn_exponent(roughness: float) -> float:
    """Blinn-Phong exponent equivalent to GGX alpha = roughness^2 (Walter et al. 2007: n = 2/alpha^2 - 2)."""
    a = max(roughness * roughness, 1e-3)
    return float(min(2.0 / (a * a) - 2.0, 1e4))


@lru_cache(maxsize=2)
def brdf_lut(size: int = 64, samples: int = specular.LUT_SAMPLES) -> np.ndarray:
    """Split-sum GGX environment BRDF (Karis 2013), (size, size, 2) of (scale, bias): row <-> roughness,
    column <-> N.V, texel centres at (i + 0.5) / size, so it samples like a GL texture. It is the table of
    `specular.dfg_lut` (the SpecularConvolve node's output, height-correlated Smith), cached: one
    implementation of the split sum, so a rendered `pbr` object and the node's LUT agree."""
    return specular.dfg_lut(size, samples)


def sample_2d(tex: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Bilinear, clamp-to-edge lookup like a GL sampler2D (u <-> column, v <-> row, 0..1)."""
    h, w = tex.shape[:2]
    x = np.clip(u * w - 0.5, 0, w - 1)
    y = np.clip(v * h - 0.5, 0, h - 1)
    x0 = np.minimum(np.floor(x).astype(np.int64), w - 2 if w > 1 else 0)
    y0 = np.minimum(np.floor(y).astype(np.int64), h - 2 if h > 1 else 0)
    fx = (x - x0)[..., None]
    fy = (y - y0)[..., None]
    x1 = np.minimum(x0 + 1, w - 1)
    y1 = np.minimum(y0 + 1, h - 1)
    top = tex[y0, x0] * (1 - fx) + tex[y0, x1] * fx
    bot = tex[y1, x0] * (1 - fx) + tex[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def fis_source(cube) -> np.ndarray:
    """The faces `accurate` pbr samples: the cube resampled (bilinear) to a power-of-two size if needed,
    so its box mips halve evenly on the GPU and here alike."""
    from .cubemap import resample_cube

    f = np.asarray(cube.faces[..., :3], np.float32)
    n = f.shape[1]
    p2 = 1 << max(0, (n - 1).bit_length())
    return f if p2 == n else resample_cube(f, p2, "bilinear").astype(np.float32)


def box_chain(faces: np.ndarray) -> list[np.ndarray]:
    """Mips of a power-of-two cube by 2x2 box per face (what glGenerateMipmap makes), level 0 first."""
    chain = [np.asarray(faces, np.float32)]
    while chain[-1].shape[1] > 1:
        f = chain[-1]
        n = f.shape[1] // 2
        chain.append(f.reshape(6, n, 2, n, 2, f.shape[3]).mean(axis=(2, 4), dtype=np.float64).astype(np.float32))
    return chain


def hammersley(n: int) -> np.ndarray:
    """(n, 2) Hammersley points as object.frag gets them (`fisU`): ((i + 0.5)/n, bit-reversed i / 2^32)."""
    return specular.hammersley(n)


def fis_table(samples: int) -> np.ndarray:
    """(samples, 4) float32 for object.frag's `fisU`: the Hammersley set every pixel shifts
    (`pbr_vndf.sample_table`)."""
    from . import pbr_vndf

    return pbr_vndf.sample_table(samples)


def fis_specular(chain: list[np.ndarray], n: np.ndarray, v: np.ndarray, f0: np.ndarray, roughness: float,
                 samples: int = FIS_SAMPLES, shift: np.ndarray | None = None) -> np.ndarray:
    """GGX specular radiance (..., 3) of `accurate` pbr at unit normals n toward unit views v (surface ->
    eye): `pbr_vndf.fis_specular` (visible-normal samples shifted per pixel by `shift`, box chain reads,
    normalised) with the DFG table's energy F0 A + B (height-correlated Smith, Schlick F)."""
    from . import pbr_vndf

    nov = np.clip(np.sum(n * v, axis=-1), 1e-4, 1.0)
    ab = sample_2d(brdf_lut(), nov, np.full(nov.shape, float(roughness)))
    energy = f0 * ab[..., :1] + ab[..., 1:]
    return pbr_vndf.fis_specular(chain, n, v, f0, roughness, energy, samples, shift)
