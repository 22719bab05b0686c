"""Environment convolutions for shading: diffuse irradiance (SH9 or exact) and GGX specular prefilter."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from nodeibl.algo import box_mips, cubemap, irradiance, pyramid, sh, specular, specular_gl
from nodeibl.color import as_rgb
from nodeibl.datatypes import SH, Cube, Image
from nodeibl.deferred import DeferredLevels
from nodeibl.gl import GLUnavailable, gl_context
from nodeibl.params import Enum, Int
from nodeibl.registry import Input, NodeType, Output, register

#: resolutions of the cheap accuracy check put in DiffuseConvolve's stats: the source is first
#: reduced (one float32 pass) to a 64^2 cube or a lat-long at most 256 wide
CHECK_SIZE = 8
CHECK_SRC_CUBE = 16
CHECK_SRC_MIP = 64
CHECK_SRC_ROWS = 32
CHECK_SRC_WIDTH = 256
#: DiffuseConvolve projects a bigger cube's box mip of this size (when it divides the face size)
SH_SOURCE_SIZE = 128


def one_source(node: str, inputs: dict[str, Any]) -> tuple[str, Any]:
    """('cube' | 'image', value) of a node fed by exactly one of its `cube` / `image` inputs (the
    engine ran `check_one_source` before compute())."""
    kind = "cube" if inputs.get("cube") is not None else "image"
    return kind, inputs[kind]


def check_one_source(connected: set[str]) -> list[str]:
    n = len({"cube", "image"} & connected)
    if n == 1:
        return []
    which = "neither" if n == 0 else "both"
    return [f"connect exactly one of inputs 'cube' or 'image' (a lat-long probe): {which} is connected"]


def rgb(a: np.ndarray) -> np.ndarray:
    """The first three channels of (..., C) data; grey is broadcast to RGB."""
    return as_rgb(a)


def latlong_pixels(image: Image, ctx: Any, node: str) -> np.ndarray:
    if image.width != 2 * image.height:
        ctx.warn(f"{node}: image is {image.width}x{image.height}, not 2:1; read as lat-long anyway")
    return rgb(image.pixels)


def _sh_meta(coeffs: np.ndarray) -> dict:
    return {k: v for k, v in sh.sh_to_json(coeffs).items() if k != "coefficients"}


@register
class DiffuseConvolve(NodeType):
    type_name = "DiffuseConvolve"
    version = 2  # 2: `exact` on awkward (non-2:1, tall) sources works at a bounded size (issue 12)
    category = "IBL"
    doc = ("Diffuse irradiance of a probe, stored as E/pi (radiance units: usable directly as a diffuse "
           "colour), plus its nine SH coefficients (Ramamoorthi & Hanrahan 2001).")
    inputs = (
        Input("cube", "cube", "the environment as a cube map", optional=True),
        Input("image", "image", "or: the environment as a lat-long probe", optional=True),
    )
    outputs = (
        Output("irradiance", "cube", "E/pi per direction (a white Lambertian surface shows this colour)"),
        Output("sh", "sh", "the radiance's SH9 coefficients L_lm (R&H order and normalisation)"),
    )
    params = (
        Enum("method", "sh9", ("sh9", "exact"),
             "sh9: reconstruct from nine SH coefficients (fast, a few % error); exact: the full "
             "clamped-cosine integral over a down-sampled source (reference quality)"),
        Int("size", 32, "irradiance face size in texels", min=1, max=1024, soft_max=128),
        Enum("window", "off", ("off", "auto"),
             "sh9: auto = cmgen's windowing (a sinc^4 filter per band, its cutoff the mildest that keeps the "
             "irradiance non-negative): less ringing, no negative irradiance, a little blur; the `sh` output "
             "stays unwindowed"),
    )
    version = 2  # SH9 of a cube bigger than 128^2 from its 128^2 box mip

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        return check_one_source(connected)

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): ~205 bytes per output texel (directions, basis, the check grid),
        plus the exact method's fixed-size blocks (~100 MiB)."""
        size = params["size"]
        return 6 * size * size * 224 + (128 * 2**20 if params["method"] == "exact" else 0)

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        kind, value = one_source(self.type_name, inputs)
        size = params["size"]
        if kind == "cube":
            src = rgb(value.faces)
            # SH9 of the cube's solid-angle box mip at SH_SOURCE_SIZE: the nine smooth harmonics barely
            # vary inside a block (coefficients within 1e-4 of the full cube's), at 1/16 of the cost
            # (box_mips.reduce_pow2: reduce_cube by halving where the factor is a power of two, ~2x faster)
            coeffs = sh.project_cube(box_mips.reduce_pow2(src, SH_SOURCE_SIZE) if src.shape[1] > SH_SOURCE_SIZE
                                     and src.shape[1] % SH_SOURCE_SIZE == 0 else src)
            meta = dict(value.meta)
        else:
            src = latlong_pixels(value, ctx, self.type_name)
            coeffs = sh.project_latlong(src)
            meta = dict(value.meta)
        ctx.progress(0.3, "SH projection")
        if params["method"] == "sh9":
            used = coeffs
            if params["window"] == "auto":
                if ctx.diagnostics:
                    ctx.stats["sh9_rel_rms_vs_exact_unwindowed"] = self._sh_error(kind, src, coeffs)
                used, cutoff = sh.auto_window(coeffs)
                ctx.stats["sh_window_cutoff"] = cutoff
            faces = sh.irradiance_cube(used, size)
            if ctx.diagnostics:
                ctx.stats["sh9_rel_rms_vs_exact"] = self._sh_error(kind, src, used)
            fine = sh.irradiance(used, cubemap.face_directions(max(size, 32)))
            low = float(min(fine.min(), faces.min() * math.pi))
            ctx.stats["sh_negative"] = bool(low < 0.0)
            ctx.stats["sh_min_irradiance_over_pi"] = low / math.pi
            if low < 0.0:
                ctx.warn(f"{self.type_name}: the SH9 irradiance goes negative (min E/pi {low / math.pi:.4g}); "
                         "use method 'exact' for this probe")
        else:
            if kind == "cube":
                dirs, power = irradiance.cube_source(src, 32)
            else:
                dirs, power = irradiance.latlong_source(src, 64)
            ctx.progress(0.5, "exact irradiance")
            e = irradiance.irradiance(dirs, power, cubemap.face_directions(size),
                                      progress=lambda f: ctx.progress(0.5 + 0.45 * f, "exact irradiance"))
            faces = (e / math.pi).astype(np.float32)
            ctx.stats["exact_source_texels"] = int(len(dirs))
        ctx.stats["method"] = params["method"]
        ctx.stats["size"] = size
        cube_meta = {**meta, "units": "E/pi (radiance)", "method": params["method"]}
        return {"irradiance": Cube(faces, meta=cube_meta), "sh": SH(coeffs, meta=_sh_meta(coeffs))}

    @staticmethod
    def _sh_error(kind: str, src: np.ndarray, coeffs: np.ndarray) -> float:
        """Relative RMS (solid-angle weighted) of SH9 vs exact irradiance on 8^2 faces: a cheap check."""
        if kind == "cube":
            # a 64^2 box mip first (one float32 pass), then 4x4 blocks with their energy centroids
            # (which keep a small bright light's position: what makes a coarse reference accurate)
            n = src.shape[1]
            mid = pyramid.reduce_cube(src, CHECK_SRC_MIP) if n > CHECK_SRC_MIP and n % CHECK_SRC_MIP == 0 else src
            dirs, power = irradiance.cube_source(mid, CHECK_SRC_CUBE)
        else:
            dirs, power = irradiance.latlong_source(pyramid.reduce_to_width(src, CHECK_SRC_WIDTH)[0],
                                                    CHECK_SRC_ROWS)
        out = cubemap.face_directions(CHECK_SIZE)
        ref = irradiance.irradiance(dirs, power, out)
        return irradiance.relative_rms(sh.irradiance(coeffs, out), ref, cubemap.texel_solid_angles(CHECK_SIZE))


@register
class SpecularConvolve(NodeType):
    type_name = "SpecularConvolve"
    category = "IBL"
    doc = ("GGX-prefiltered mip chain (importance sampled, PDF-based source mip selection, 4x the samples "
           "per level down the chain) and the "
           "split-sum DFG table (GGX, Smith height-correlated) for the pbr shader.")
    inputs = (Input("cube", "cube", "the environment"),)
    outputs = (
        Output("prefiltered", "cube", "level i: size >> i, perceptual roughness per level_mapping (linear: "
               "i / (levels - 1)), alpha = r^2"),
        Output("brdf_lut", "image", "64x64 (scale, bias): column n.v, row roughness (row 0 = smooth)"),
    )
    params = (
        Int("size", 128, "face size of level 0 (roughness 0, the source resampled)", min=1, max=2048,
            soft_max=512),
        Int("levels", 6, "number of mip levels (at most log2(size) + 1)", min=1, max=12),
        Int("samples", 128, "GGX samples per texel of level 1; level i takes samples * 4^(i-1), at most "
            "max(samples, 2048), so every level costs at most what level 1 costs (wide lobes need them)",
            min=1, max=4096, soft_max=1024),
        Enum("backend", "gpu", ("gpu", "numpy"), "gpu: one compute pass per level (specular_prefilter.comp, "
             "the same samples and mips as numpy); numpy: the reference implementation"),
        Enum("level_mapping", "linear", specular.LEVEL_MAPPINGS,
             "roughness of mip level i: linear r = i / (levels - 1), lod = r (levels - 1); filament: "
             "lod = r (2 - r) (levels - 1), Filament's perceptualRoughnessToLod (for its shaders)"),
    )
    version = 3  # level i takes samples * 4^(i-1), capped (specular.level_samples)

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): ~8x the source for its mip chain and the level-0 resample, the
        output chain, and ~320 bytes per texel of level 1 (frames, directions, accumulator)."""
        cube: Cube = inputs["cube"]
        size = params["size"]
        src = cube.faces.nbytes
        out = 6 * size * size * cube.faces.shape[-1] * 4 * 4 // 3
        level1 = 6 * (size // 2) ** 2 if params["levels"] > 1 else 0
        return 8 * src + out + 320 * level1

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        cube: Cube = inputs["cube"]
        size, samples = params["size"], params["samples"]
        levels = params["levels"]
        most = int(math.log2(size)) + 1
        if levels > most:
            ctx.warn(f"{self.type_name}: {levels} levels do not fit a {size}^2 cube; using {most}")
            levels = most
        src = rgb(cube.faces)
        step = lambda f: ctx.progress(0.9 * f, "GGX prefilter")  # noqa: E731
        backend, mapping = params["backend"], params["level_mapping"]
        if backend == "gpu":
            try:
                gl_context()  # here, not when a consumer first reads a level: the fallback is this node's
                plan = specular_gl.GLPrefilter(src, size, levels, samples, mapping)
            except GLUnavailable as exc:
                ctx.warn(f"OpenGL unavailable, using the numpy reference: {exc}")
                backend = "numpy"
            else:
                # levels > 0 run on the GPU when a consumer first reads them (realtime pbr with environment
                # lights reads none: it filters its own residual), the same pass as an eager prefilter_gl
                chain, rough = [plan.level_zero], plan.roughness
                mips = DeferredLevels(plan.shapes, plan.levels)
        if backend == "numpy":
            chain, rough = specular.prefilter(src, size, levels, samples, progress=step, mapping=mapping)
            mips = tuple(chain[1:])
        ctx.stats["backend"] = backend
        lut = specular_gl.dfg_lut_gl(64) if backend == "gpu" else specular.dfg_lut(64)
        ctx.progress(0.95, "DFG table")
        ctx.stats["levels"] = levels
        ctx.stats["roughness"] = [round(r, 6) for r in rough]
        ctx.stats["sizes"] = [size] + [max(1, size >> i) for i in range(1, levels)]
        ctx.stats["samples"] = [specular.level_samples(samples, i) for i in range(1, levels)]
        ctx.stats["lut"] = "64x64 GGX + Smith height-correlated, (scale, bias)"
        if levels > 1 and ctx.diagnostics:
            ctx.stats.update(self._accuracy(src, rough, samples))
        lod = "r * (levels - 1)" if mapping == "linear" else "r * (2 - r) * (levels - 1)"
        meta = {**cube.meta, "roughness": f"perceptual r per level, alpha = r^2, lod = {lod}",
                "level_mapping": mapping}
        ctx.stats["level_mapping"] = mapping
        lut_meta = {"axes": "column: n.v (texel centres), row: perceptual roughness (row 0 = 0)",
                    "channels": "scale, bias: specular = prefiltered * (f0 * scale + bias)",
                    "model": "GGX, Smith height-correlated visibility"}
        return {"prefiltered": Cube(chain[0], mips=mips, roughness=tuple(rough), meta=meta),
                "brdf_lut": Image(lut, lut_meta)}

    @staticmethod
    def _accuracy(src: np.ndarray, rough: list[float], samples: int) -> dict[str, float]:
        """The estimator's relative RMS against the brute-force GGX integral at the level nearest
        roughness 0.5, on 4^2 faces from a 16^2 copy of the source (milliseconds)."""
        i = min(range(1, len(rough)), key=lambda k: abs(rough[k] - 0.5))
        r = rough[i]
        small = pyramid.reduce_cube(src, min(16, src.shape[1]))
        chain = specular.source_chain(small)
        est = specular.prefilter_level(chain, 4, r, specular.level_samples(samples, i))
        ref = specular.prefilter_reference(small, cubemap.face_directions(4), r).reshape(est.shape)
        err = irradiance.relative_rms(est, ref, cubemap.texel_solid_angles(4))
        return {"ggx_check_roughness": r, "ggx_rel_rms_vs_bruteforce": err}
