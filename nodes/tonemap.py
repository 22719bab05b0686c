"""Tone-mapping and post nodes: SCurve, Retinex, Bloom, Exposure (seed report 4.5.2-4.5.3).

Thin wrappers: the maths is in nodeibl.algo.tonemap (numpy reference) and nodeibl.algo.tonemap_gl
(GLSL passes). Every node sanitises its input (NaN/Inf/negatives, counted in stats), works on the
colour channels and passes alpha through unchanged.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from typing import Any

import numpy as np

from nodeibl.algo import tonemap as ref
from nodeibl.algo import tonemap_gl as glp
from nodeibl.algo.gpu_image import max_texture_size
from nodeibl.color import DISPLAY_ENCODING
from nodeibl.context import ComputeContext
from nodeibl.datatypes import Image
from nodeibl.gl import GLUnavailable
from nodeibl.params import Bool, Enum, Float, Int
from nodeibl.registry import Input, NodeType, Output, register

BACKENDS = ("gpu", "numpy")


def _backend_param() -> Any:
    return Enum("backend", "gpu", BACKENDS, "gpu: GLSL passes; numpy: the reference implementation")


def _split(pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """Colour channels as RGB (grey is broadcast) and the alpha channel if there is one."""
    c = pixels.shape[2]
    alpha = pixels[:, :, c - 1:] if c in (2, 4) else None
    colour = pixels[:, :, : (3 if c >= 3 else 1)]
    if colour.shape[2] == 1:
        colour = np.repeat(colour, 3, axis=2)
    return colour, alpha


def _merge(rgb: np.ndarray, like: np.ndarray, alpha: np.ndarray | None) -> np.ndarray:
    colour = rgb if like.shape[2] >= 3 else rgb[:, :, :1]
    return colour if alpha is None else np.concatenate([colour, alpha], axis=2)


_FACTS: weakref.WeakKeyDictionary[Image, dict[Any, Any]] = weakref.WeakKeyDictionary()


def _facts(img: Image) -> dict[Any, Any]:
    """What the tone nodes learnt about an input image (clean or not, its log-average), kept while the
    image lives. Why: during a slider drag the input is the same cached image on every move, and
    these full-image reductions were a third of the node's time. Engine values are never changed
    in place; a different pixel buffer starts afresh."""
    facts = _FACTS.get(img)
    if facts is None or facts["pixels"] is not img.pixels:
        facts = _FACTS[img] = {"pixels": img.pixels}
    return facts


def _use_gpu(ctx: ComputeContext, params: dict[str, Any], rgb: np.ndarray) -> bool:
    if params["backend"] != "gpu":
        return False
    try:
        limit = max_texture_size()
    except GLUnavailable as exc:
        ctx.warn(f"OpenGL unavailable, using the numpy reference: {exc}")
        return False
    h, w = rgb.shape[:2]
    if max(h, w) > limit:
        ctx.warn(f"image {w}x{h} exceeds the GL texture limit {limit}; using the numpy reference")
        return False
    return True


def _run(ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any],
         gpu: Callable[..., np.ndarray], cpu: Callable[[np.ndarray], np.ndarray],
         encoding: str | None = None, pointwise: bool = False) -> dict[str, Any]:
    """Sanitise, run on the GPU (or the numpy reference), merge alpha back. `encoding` "display" marks
    the result as display-referred, so writers and the viewer show it as is (no second sRGB curve).

    `pointwise` nodes (whose GL passes read only .rgb of the input: the per-texel ones, and Bloom) get
    a clean RGBA input as is, and `gpu(src, read_channels)` reads RGBA back, whose alpha is then
    copied from the input. Why: on a 1024² RGBA render, slicing RGB out, uploading and reading back
    3 channels and concatenating alpha cost 3x the pass itself (the editor runs this on every slider
    move)."""
    img = inputs["image"]  # a required input: the engine has checked it is connected
    px = img.pixels
    c = px.shape[2]
    facts = _facts(img)
    if "clean" not in facts:
        facts["clean"] = c >= 3 and ref.is_clean(px)
    whole = facts["clean"]  # alpha clean too: nothing to sanitise in the colour channels
    if whole:
        colour, alpha = px[:, :, :3], (px[:, :, 3:] if c == 4 else None)
        rgb, report = colour, ref.SanitizeReport()
    else:
        colour, alpha = _split(px)
        rgb, report = ref.sanitize(colour)
    ctx.stats.update(report.stats())
    if report.total:
        ctx.warn(report.message())
    use_gpu = _use_gpu(ctx, params, rgb)
    ctx.stats["backend"] = "gpu" if use_gpu else "numpy"
    ctx.progress(0.1, "tone mapping")
    meta = dict(img.meta)
    if encoding:
        meta["encoding"] = encoding
    if use_gpu and pointwise and whole and c == 4:
        out = gpu(px, read_channels=4)
        out[:, :, 3] = px[:, :, 3]
        return {"image": Image(out, meta)}
    out = gpu(rgb) if use_gpu else cpu(rgb)
    return {"image": Image(_merge(out, px, alpha), meta)}


class _ToneNode(NodeType):
    category = "Tone"
    uses_gl = True
    bypass_input = "image"
    inputs = (Input("image", "image", "linear float image (alpha passes through)"),)
    outputs = (Output("image", "image"),)


@register
class SCurve(_ToneNode):
    type_name = "SCurve"
    doc = "Global Naka-Rushton S-curve R = I^n / (I^n + sigma^n) per channel (seed equation 9)."
    params = (
        Float("n", 0.9, "sensitivity exponent (contrast)", min=0.2, max=2.0),
        Float("sigma", 0.5, "semi-saturation: the intensity mapped to 0.5", min=1e-6, max=1e6,
              soft_min=0.01, soft_max=4.0),
        Bool("adapt", False, "multiply sigma by the image's log-average luminance (Reinhard's key)"),
        Float("exposure", 0.0, "exposure in stops, applied first", min=-20.0, max=20.0,
              soft_min=-8.0, soft_max=8.0),
        _backend_param(),
    )

    def compute(self, ctx, inputs, params):
        n, exposure = params["n"], params["exposure"]

        facts = _facts(inputs["image"]) if isinstance(inputs.get("image"), Image) else {}

        def sigma_of(rgb: np.ndarray) -> float:
            s = float(params["sigma"])
            if params["adapt"]:
                key = ("log_average", float(exposure))
                if key not in facts:
                    facts[key] = ref.scurve_key(rgb, exposure)
                s *= facts[key]
            ctx.stats["sigma_used"] = s
            return s

        return _run(ctx, inputs, params,
                    lambda rgb, read_channels=3: glp.scurve(rgb, n, sigma_of(rgb), exposure,
                                                            read_channels=read_channels),
                    lambda rgb: ref.scurve(rgb, n, sigma_of(rgb), exposure), encoding=DISPLAY_ENCODING,
                    pointwise=True)

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): the numpy path keeps ~15 floats per pixel alive (sanitised copy,
        powers, output), the GPU path the read-back output and alpha merge (<= 9 with `adapt`)."""
        from nodeibl.peaks import KIB, gpu_planned, image_size

        size = image_size(inputs.get("image"))
        if size is None:
            return 0
        h, w, _c = size
        return h * w * (40 if gpu_planned(params, h, w) else 64) + 64 * KIB


@register
class Retinex(_ToneNode):
    type_name = "Retinex"
    doc = ("Rahman multiscale Retinex (seed equation 10): per channel exp(sum_n w_n (log I - k log(I * G_n))),"
           " Gaussian surrounds sigma_min * sigma_ratio^(n-1), then mapped to display range.")
    params = (
        Int("scales", 4, "number of surround scales N", min=1, max=8),
        Float("f", 0.0, "scale weighting exponent: w_n ~ (N - n + 1)^f", min=-0.3, max=0.3),
        Float("k", 0.8, "weight of the surround (1: pure ratio, 0: identity in log)", min=0.0, max=2.0,
              soft_max=1.0),
        Float("sigma_min", 5.0, "smallest surround sigma (pixels)", min=0.1, max=10000.0, soft_max=50.0),
        Float("sigma_ratio", 3.0, "ratio between successive surround sigmas", min=1.0, max=10.0),
        Float("epsilon", 1e-4, "floor of intensities before the log", min=1e-12, max=1.0),
        Enum("normalize", "percentile", ref.RETINEX_NORMALIZE,
             "percentile: map the log result's [clip_low, clip_high] percentiles to [0, 1]; none: exp(result)"),
        Float("clip_low", 0.5, "lower percentile mapped to 0", min=0.0, max=50.0),
        Float("clip_high", 99.5, "upper percentile mapped to 1", min=50.0, max=100.0),
        _backend_param(),
    )

    _KEYS = ("scales", "f", "k", "sigma_min", "sigma_ratio", "epsilon", "normalize", "clip_low", "clip_high")

    def check(self, params, connected):
        if params.get("clip_low", 0.0) >= params.get("clip_high", 100.0):
            return ["clip_low must be below clip_high"]
        return []

    def compute(self, ctx, inputs, params):
        kw = {k: params[k] for k in self._KEYS}

        def finish(result: tuple[np.ndarray, tuple[float, float]]) -> np.ndarray:
            out, (lo, hi) = result
            if params["normalize"] == "percentile":
                ctx.stats["log_low"], ctx.stats["log_high"] = lo, hi
            return out

        return _run(ctx, inputs, params, lambda rgb: finish(glp.retinex(rgb, **kw)),
                    lambda rgb: finish(ref.retinex(rgb, **kw)),
                    encoding=DISPLAY_ENCODING if params["normalize"] == "percentile" else None)

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): numpy ~30 floats per pixel (log image, pyramid, surrounds), GPU ~8
        (read-back log image), plus up to ~1.5 MiB for the percentile subsample."""
        from nodeibl.peaks import KIB, gpu_planned, image_size

        size = image_size(inputs.get("image"))
        if size is None:
            return 0
        h, w, _c = size
        if gpu_planned(params, h, w):
            return h * w * 32 + 1536 * KIB
        return h * w * 120 + 256 * KIB


@register
class Bloom(_ToneNode):
    type_name = "Bloom"
    doc = ("Glow around bright areas, added on top (never tone-maps: with nothing above threshold and knee 0"
           " the image is unchanged). The added energy is intensity times the bright part's.")
    params = (
        Enum("method", "multiscale", ref.BLOOM_METHODS,
             "seed: smoothstep bright pass, one Gaussian; multiscale: soft knee, 13-tap down / tent up chain"),
        Float("threshold", 1.0, "brightness (largest channel) where bloom starts", min=0.0, max=1e6,
              soft_max=4.0),
        Float("knee", 0.5, "softness of the threshold (0: hard)", min=0.0, max=1e6, soft_max=2.0),
        Float("intensity", 0.5, "fraction of the bright part's energy spread as glow", min=0.0, max=10.0,
              soft_max=2.0),
        Float("radius", 10.0, "seed method: Gaussian sigma in pixels", min=0.1, max=10000.0, soft_max=100.0),
        Int("levels", 6, "multiscale method: number of down-sample levels", min=1, max=16),
        Bool("karis", True, "multiscale method: Karis average on the first level (suppresses fireflies,"
                            " removes some of their energy)"),
        _backend_param(),
    )

    def compute(self, ctx, inputs, params):
        args = (params["method"], params["threshold"], params["knee"], params["intensity"], params["radius"],
                params["levels"], params["karis"])
        return _run(ctx, inputs, params,
                    lambda rgb, read_channels=3: glp.bloom(rgb, *args, read_channels=read_channels),
                    lambda rgb: ref.bloom(rgb, *args), pointwise=True)

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): numpy multiscale ~28 floats per pixel (bright pass, down/up chain),
        seed ~20 (bright pass, blur pyramid), GPU ~8 (read-back and alpha merge)."""
        from nodeibl.peaks import KIB, gpu_planned, image_size

        size = image_size(inputs.get("image"))
        if size is None:
            return 0
        h, w, _c = size
        per_pixel = 32 if gpu_planned(params, h, w) else (116 if params["method"] == "multiscale" else 84)
        return h * w * per_pixel + 64 * KIB


@register
class Exposure(_ToneNode):
    type_name = "Exposure"
    doc = "Exposure in stops, then a display encoding (sRGB or gamma) for viewing and PNG output."
    params = (
        Float("exposure", 0.0, "exposure in stops", min=-20.0, max=20.0, soft_min=-8.0, soft_max=8.0),
        Enum("transform", "srgb", ref.DISPLAY_TRANSFORMS, "display encoding after exposure"),
        Float("gamma", 2.2, "gamma transform: output = x^(1/gamma)", min=0.1, max=10.0),
        Bool("clamp", False, "clamp the result to [0, 1]"),
        _backend_param(),
    )

    def compute(self, ctx, inputs, params):
        args = (params["exposure"], params["transform"], params["gamma"], params["clamp"])
        return _run(ctx, inputs, params, lambda rgb, read_channels=3: glp.display(rgb, *args, read_channels),
                    lambda rgb: ref.display(rgb, *args),
                    encoding=DISPLAY_ENCODING if params["transform"] != "linear" else None, pointwise=True)

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): numpy ~13 floats per pixel (scaled copy, curve temporaries,
        output), GPU ~7 (read-back and alpha merge)."""
        from nodeibl.peaks import KIB, gpu_planned, image_size

        size = image_size(inputs.get("image"))
        if size is None:
            return 0
        h, w, _c = size
        return h * w * (32 if gpu_planned(params, h, w) else 56) + 64 * KIB
