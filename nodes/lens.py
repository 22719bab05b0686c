"""Lens effects on a render (seed report 5.2, "more effects ... such as depth of field, glow, glare"):
DepthOfField (thin-lens circle of confusion from RenderToFBO's `depth`) and Glare (streaks/star).

The references are numpy (nodeibl.algo.dof, nodeibl.algo.glare); `backend` gpu (default) runs the same
maths as GLSL passes (nodeibl.algo.lens_gl, shaders/dof_gather.frag, glare_*.frag) and falls back to
numpy, with a warning, without GL or past the texture limit. Both work on the colour channels,
sanitise them like the tone nodes (counted in stats) and pass alpha through.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo import dof, glare, lens_gl
from nodeibl.algo.gpu_image import max_texture_size
from nodeibl.algo.tonemap import sanitize
from nodeibl.context import ComputeContext
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.gl import GLUnavailable
from nodeibl.params import Enum, Float, Int
from nodeibl.registry import Input, NodeType, Output, register


def _colour(ctx: ComputeContext, img: Any, port: str = "image") -> tuple[Image, np.ndarray, np.ndarray | None]:
    if not isinstance(img, Image):
        raise InputError(f"{ctx.node_type} '{ctx.node_id}': input '{port}' is not connected to an image")
    rgb, report = sanitize(img.rgb)
    ctx.stats.update(report.stats())
    if report.total:
        ctx.warn(report.message())
    alpha = img.pixels[:, :, 3:4] if img.channels == 4 else None
    return img, rgb, alpha


def _backend_param() -> Any:
    return Enum("backend", "gpu", ("gpu", "numpy"), "gpu: GLSL passes; numpy: the reference implementation")


def _use_gpu(ctx: ComputeContext, params: dict[str, Any], size: tuple[int, int]) -> bool:
    """True for backend gpu when GL is there and a (w, h) texture fits (else a warning, numpy)."""
    if params["backend"] != "gpu":
        ctx.stats["backend"] = "numpy"
        return False
    try:
        limit = max_texture_size()
    except GLUnavailable as exc:
        ctx.warn(f"OpenGL unavailable, using the numpy reference: {exc}")
        limit = 0
    if 0 < limit < max(size):
        ctx.warn(f"{ctx.node_type}: {size[0]}x{size[1]} texels exceed the GL texture limit {limit}; "
                 "using the numpy reference")
    ok = 0 < limit and max(size) <= limit
    ctx.stats["backend"] = "gpu" if ok else "numpy"
    return ok


def _out(img: Image, rgb: np.ndarray, alpha: np.ndarray | None) -> Image:
    px = rgb if alpha is None else np.concatenate([rgb, alpha], axis=2)
    return Image(px, dict(img.meta))


@register
class DepthOfField(NodeType):
    type_name = "DepthOfField"
    category = "Tone"
    uses_gl = True
    bypass_input = "image"
    doc = ("Thin-lens depth of field: each pixel is spread over its circle of confusion "
           "c = (f/N) f/(z_f - f) |z - z_f|/z (scene units = metres), sharp foreground kept sharp "
           "against a blurred background (no halo at depth edges).")
    inputs = (Input("image", "image", "the render (linear, alpha passes through)"),
              Input("depth", "image", "linear view depth, e.g. RenderToFBO.depth (+inf: background)"))
    outputs = (Output("image", "image"), Output("coc", "image", "circle-of-confusion diameter, pixels"))
    params = (
        Float("focus_distance", 3.5, "distance in focus along the view axis (scene units, metres)",
              min=1e-3, soft_max=20.0),
        Float("f_stop", 2.8, "aperture N = f / A; smaller = shallower focus", min=0.05, max=64.0,
              soft_min=0.5, soft_max=22.0),
        Float("focal_length", 0.0, "lens focal length in mm; 0: the one that gives the render's field "
              "of view on the sensor", min=0.0, max=2000.0, soft_max=300.0),
        Float("sensor_height", 24.0, "sensor height in mm (24: full frame)", min=0.1, max=500.0),
        Int("max_radius", 16, "largest blur radius in pixels (numpy: cost grows with its square; gpu: "
            "with the blurred ring only)", min=0, max=64),
        _backend_param(),
    )

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        img, rgb, alpha = _colour(ctx, inputs.get("image"))
        depth = inputs.get("depth")
        if not isinstance(depth, Image):
            raise InputError(f"DepthOfField '{ctx.node_id}': input 'depth' is not connected to an image")
        if (depth.width, depth.height) != (img.width, img.height):
            raise InputError(f"DepthOfField '{ctx.node_id}': depth is {depth.width}x{depth.height}, the image "
                             f"{img.width}x{img.height}: they must match")
        focal = params["focal_length"]
        if focal <= 0:
            fov = (depth.meta.get("camera") or img.meta.get("camera") or {}).get("fov")
            if fov is None:
                raise InputError(f"DepthOfField '{ctx.node_id}'.focal_length: 0 needs a render's camera "
                                 "(fov) on the depth input; set a focal length in mm")
            focal = dof.focal_length_from_fov(float(fov), params["sensor_height"])
        try:
            coc = dof.coc_pixels(depth.pixels[:, :, 0], params["focus_distance"], params["f_stop"], focal,
                                 params["sensor_height"], img.height)
        except ValueError as exc:
            raise InputError(f"DepthOfField '{ctx.node_id}'.focus_distance: {exc}") from None
        pad = 2 * int(np.ceil(min(float(np.nan_to_num(coc, posinf=1e9).max(initial=0.0)) / 2, params["max_radius"])))
        if _use_gpu(ctx, params, (img.width + pad, img.height + pad)):
            out, info = lens_gl.depth_of_field_gl(rgb, coc, depth.pixels[:, :, 0], params["max_radius"])
        else:
            out, info = dof.depth_of_field(rgb, coc, depth.pixels[:, :, 0], params["max_radius"],
                                           ctx.check_cancelled,
                                           progress=lambda f: ctx.progress(0.95 * f, "gathering discs"))
        ctx.stats.update(info)
        ctx.stats["focal_length_mm"] = round(float(focal), 3)
        ctx.stats["coc_at_infinity_px"] = round(float(dof.coc_pixels(np.array([np.inf]), params["focus_distance"],
                                                                     params["f_stop"], focal,
                                                                     params["sensor_height"], img.height)[0]), 3)
        return {"image": _out(img, out, alpha), "coc": Image(coc[:, :, None], {"kind": "coc", "units": "px"})}

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): ~18 floats per pixel (colour copy, circle of confusion, depth,
        gather accumulators and weights, output) and ~7 per pixel of the copies padded by up to
        max_radius on each side (radius, depth, area, colour), and a block of the disc-area table
        (64 radii x (2 max_radius + 3)^2 offsets, float64 and its clip)."""
        from nodeibl.peaks import KIB, image_size

        size = image_size(inputs.get("image"))
        if size is None:
            return 0
        h, w, _c = size
        pad = params["max_radius"]
        return 72 * h * w + 28 * (h + 2 * pad) * (w + 2 * pad) + 16 * 64 * (2 * pad + 3) ** 2 + 64 * KIB


@register
class Glare(NodeType):
    type_name = "Glare"
    category = "Tone"
    uses_gl = True
    bypass_input = "image"
    doc = ("Streak/star glare: the part of each pixel above `threshold` luminance is spread along `streaks` "
           "rays (exponential falloff); energy conserving (the image's total is unchanged). Use it before or "
           "after the S-curve, like Bloom (the seed's glow).")
    inputs = (Input("image", "image", "linear float image (alpha passes through)"),)
    outputs = (Output("image", "image"), Output("glare", "image", "the streak layer alone (bright part * star)"))
    params = (
        Float("threshold", 1.0, "luminance above which pixels glare (the part above it spreads)", min=0.0,
              soft_max=16.0),
        Float("strength", 0.1, "share of the bright part moved into the streaks", min=0.0, max=1.0),
        Int("streaks", 4, "rays of the star, at equal angles (2: one line, 4: a cross, 6: a star)", min=1,
            max=16),
        Float("angle", 45.0, "direction of the first ray, degrees counter-clockwise from +x", soft_min=-180.0,
              soft_max=180.0),
        Float("length", 24.0, "ray falloff length in pixels (a^t with a = exp(-1/length))", min=0.5,
              max=200.0, soft_max=100.0),
        _backend_param(),
    )

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        img, rgb, alpha = _colour(ctx, inputs.get("image"))
        args = (params["threshold"], params["strength"], params["streaks"], params["angle"], params["length"])
        gpu = _use_gpu(ctx, params, (img.width + 2, img.height + 2))
        out, layer = lens_gl.glare_gl(rgb, *args) if gpu else \
            glare.glare(rgb, *args, progress=lambda f: ctx.progress(0.9 * f, "streaks"))
        ctx.stats["bright_energy"] = float(glare.bright_pass(rgb, params["threshold"]).sum())
        ctx.stats["taps_per_ray"] = 4 ** glare.ray_passes(params["length"])
        return {"image": _out(img, out, alpha), "glare": Image(layer, {"kind": "glare"})}


    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): ~20 floats per pixel (colour copy, bright pass, one ray's passes,
        streak layer, output), independent of length and streaks (rays accumulate in place)."""
        from nodeibl.peaks import KIB, image_size

        size = image_size(inputs.get("image"))
        return 0 if size is None else size[0] * size[1] * 84 + 64 * KIB
