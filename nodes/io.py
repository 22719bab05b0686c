"""Input/output nodes: HDRLoad (read a probe or image), Save (write mid-graph, like Nuke's Write),
Constant (a flat colour image, e.g. a uniform environment)."""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.context import ComputeContext
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.io.images import COLORSPACES, PRECISIONS, READ_EXTS, write_image
from nodeibl.params import Color, Enum, Float, Int, Path
from nodeibl.registry import Input, NodeType, Output, register
from nodeibl.stats import image_stats

NONFINITE = ("repair", "error", "keep")


@register
class HDRLoad(NodeType):
    type_name = "HDRLoad"
    category = "Input"
    version = 3  # 2: colorspace param, float TIFFs linear, EXIF in meta/stats; non-finite pixels repaired (`nonfinite`)
    #: numpy/OpenImageIO only, no GL, no shared state: the engine may run it on a worker thread (nodeibl.dispatch)
    threadsafe = True
    doc = ("Read a Radiance .hdr, OpenEXR or LDR (PNG/JPEG/TIFF) image as float32; LDR brackets keep "
           "their EXIF exposure time, f-number and ISO (stats and meta) for MergeExposures.")
    outputs = (Output("image", "image", "linear RGB(A) radiance"),)
    params = (Path("path", "", "image file; relative paths resolve against the graph file's folder",
                   filters=tuple(sorted(READ_EXTS))),
              Enum("colorspace", "auto", COLORSPACES,
                   "auto: 8/16-bit files are sRGB, float files linear; srgb: decode the sRGB curve; "
                   "linear: scale code values to [0, 1]; raw: the same, marked as camera code values "
                   "for response recovery (MergeExposures)"),
              Enum("nonfinite", "repair", NONFINITE,
                   "NaN/±Inf pixels: repair (NaN and -Inf -> 0, +Inf -> the largest finite value of "
                   "its channel), error (refuse the file) or keep; counted and warned either way"))

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        return [] if params["path"] else ["param 'path' is empty: choose an image file"]

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        from nodeibl.io.images import read_image

        path = ctx.resolve_path(params["path"])
        pixels, meta = read_image(path, ctx.memory_limit, params.get("colorspace", "auto"),
                                  progress=lambda f: ctx.progress(0.9 * f, "decoding"))
        policy = params.get("nonfinite", "repair")
        # One float32 sum sees any NaN/Inf sample (a finite image can only overflow it above ~1e31 per
        # pixel, and then the exact count below finds nothing): no extra pass for clean probes.
        if not np.isfinite(pixels.sum(dtype=np.float32)):
            counts = handle_nonfinite(pixels, policy, str(path))
            if counts:
                ctx.stats["nonfinite"] = counts
                ctx.warn(f"{path}: {_count_text(counts)} non-finite samples "
                         f"({'repaired' if policy == 'repair' else 'kept'})")
        meta["path"] = params["path"]
        if ctx.diagnostics:  # luminance range and mean: a few passes over the image, when asked
            ctx.stats.update(image_stats(pixels, dynamic_range=False))
        else:
            ctx.stats.update({"width": int(pixels.shape[1]), "height": int(pixels.shape[0]),
                              "channels": int(pixels.shape[2])})
        ctx.stats.update({k: meta[k] for k in ("colorspace", "exposure_time", "f_number", "iso") if k in meta})
        return {"image": Image(pixels, meta)}


def handle_nonfinite(pixels: np.ndarray, policy: str, where: str) -> dict[str, int]:
    """Count NaN/+Inf/-Inf samples; repair them in place, refuse them, or keep them (per `policy`).

    Repair: NaN and -Inf become 0; +Inf becomes the largest finite value of its channel (a clipped
    sun, not a black hole). Returns the counts (empty when every sample is finite)."""
    if np.isfinite(pixels.sum()):  # one SIMD pass, no mask: NaN/Inf propagate (an overflow only costs the scan)
        return {}
    finite = np.isfinite(pixels)
    if finite.all():
        return {}
    nan = int(np.isnan(pixels).sum())
    pos = int(np.isposinf(pixels).sum())
    neg = int(pixels.size - finite.sum()) - nan - pos
    counts = {k: v for k, v in (("nan", nan), ("posinf", pos), ("neginf", neg)) if v}
    if policy == "error":
        raise InputError(f"{where}: {_count_text(counts)} non-finite samples (set nonfinite to repair or keep)")
    if policy == "repair":
        for c in range(pixels.shape[2]):
            chan = pixels[:, :, c]
            ok = finite[:, :, c]
            top = float(chan[ok].max()) if ok.any() else 0.0
            chan[np.isposinf(chan)] = max(top, 0.0)
            chan[~np.isfinite(chan)] = 0.0
    return counts


def _count_text(counts: dict[str, int]) -> str:
    names = {"nan": "NaN", "posinf": "+Inf", "neginf": "-Inf"}
    return ", ".join(f"{n} {names[k]}" for k, n in counts.items())


@register
class Save(NodeType):
    type_name = "Save"
    category = "Output"
    doc = "Write the image to disk (atomically) and pass it through, so it can sit mid-graph."
    inputs = (Input("image", "image"),)
    outputs = (Output("image", "image", "the input, unchanged"),)
    params = (
        Path("path", "render.png", "output file: .png/.jpg (8-bit sRGB), .hdr/.exr (float) or .ktx2 (a 2D "
             "RGBA16F/32F texture)", filters=(".png", ".jpg", ".hdr", ".exr", ".ktx2"), output=True),
        Float("exposure", 0.0, "exposure in stops applied to the written file only", soft_min=-10, soft_max=10),
        Enum("precision", "auto", PRECISIONS,
             "EXR sample type: auto = half where every value survives it within 1e-3 relative, else float32"),
    )
    cacheable = False  # writing is its side effect: it must run whenever its output is requested
    bypass_input = "image"

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        if not params["path"]:
            raise InputError("param 'path' is empty")
        target = ctx.resolve_path(params["path"])
        image = inputs["image"]
        if not getattr(ctx, "write_outputs", True):  # the editor: written on an explicit Write only
            ctx.stats["not_written"] = str(target)
            return {"image": image}
        policy = getattr(ctx, "write_policy", None)
        if policy is not None:
            policy.check(target, "Save path")
        write_image(target, image.pixels, params["exposure"], image.display_referred,
                    params.get("precision", "auto"))
        ctx.stats["written"] = str(target)
        return {"image": image}


@register
class Constant(NodeType):
    type_name = "Constant"
    category = "Input"
    doc = "A flat colour image (linear radiance): a uniform environment as a 2:1 lat-long by default."
    outputs = (Output("image", "image"),)
    params = (
        Color("color", [1.0, 1.0, 1.0], "linear RGB radiance", soft_max=4.0),
        Float("intensity", 1.0, "multiplier on color", min=0.0, soft_max=16.0),
        Int("width", 64, "width in pixels", min=1, max=16384),
        Int("height", 32, "height in pixels", min=1, max=16384),
    )

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        return params["width"] * params["height"] * 3 * 4

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        rgb = np.asarray(params["color"], np.float32) * np.float32(params["intensity"])
        pixels = np.broadcast_to(rgb, (params["height"], params["width"], 3)).copy()
        return {"image": Image(pixels)}
