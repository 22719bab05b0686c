"""MergeExposures: bracketed LDR photographs (HDRLoad, any colorspace) -> one linear HDR image and the
camera response curve (seed report section 2: the probe starts as a set of exposures).

The maths is in nodeibl.algo.merge. HDRLoad decodes 8/16-bit files as sRGB by default; the node
undoes that decoding (it is exact in float32) so it always works on the camera's code values.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo import merge as mg
from nodeibl.context import ComputeContext
from nodeibl.datatypes import Curve, Image
from nodeibl.errors import InputError
from nodeibl.io.images import linear_to_srgb
from nodeibl.params import Enum, Float, String
from nodeibl.registry import Input, NodeType, Output, register


def code_values(image: Image) -> np.ndarray:
    """The camera's code values in [0, 1] (RGB) of a bracket as HDRLoad decoded it."""
    rgb = image.rgb
    if image.meta.get("colorspace") == "srgb" or (image.meta.get("srgb") and "colorspace" not in image.meta):
        return linear_to_srgb(rgb)
    return np.clip(rgb, 0.0, 1.0)


@register
class MergeExposures(NodeType):
    type_name = "MergeExposures"
    category = "Input"
    doc = ("Merge bracketed LDR exposures of a static scene into linear HDR radiance (absolute up to the "
           "exposure scale), recovering the camera response (Debevec & Malik 1997 or Robertson 1999) "
           "or assuming sRGB/linear; hat weighting ignores clipped codes.")
    inputs = (Input("images", "image", "the brackets (HDRLoad, any order), all the same size", multi=True),)
    outputs = (Output("image", "image", "linear HDR radiance: E = X(z) / t"),
               Output("response", "curve", "exposure X per code value z in [0, 1], per channel"))
    params = (
        String("exposure_times", "", "seconds per image in edge order, comma separated, fractions "
               "allowed (1/60, 1/15, 0.25); empty: the images' EXIF ExposureTime (scaled by ISO / f-number^2 "
               "relative to the first image when every image has both)"),
        Enum("response", "debevec", mg.RESPONSES,
             "debevec: least-squares recovery with smoothness; robertson: iterative recovery; "
             "srgb / linear: a known camera curve (no recovery)"),
        Float("smoothness", 10.0, "Debevec's lambda: weight of the g'' = 0 rows against the data",
              min=0.0, max=10000.0, soft_max=100.0),
        Enum("weighting", "auto", mg.WEIGHTINGS,
             "hat: Debevec's triangle, trusting mid-range codes most; gaussian: Robertson's bump; uniform: "
             "equal weights; all drop codes 0 and 255 (clipped); auto: gaussian for robertson, else hat"),
    )

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        images = [im for im in (inputs.get("images") or []) if isinstance(im, Image)]
        where = f"MergeExposures '{ctx.node_id}'"
        if len(images) < 2:
            raise InputError(f"{where}: needs at least two bracketed images, got {len(images)}")
        times = self._times(where, images, params["exposure_times"])
        codes = [code_values(im) for im in images]
        try:
            image, curve, info = mg.merge_exposures(codes, times, params["response"], params["smoothness"],
                                                    params["weighting"], progress=ctx.progress)
        except ValueError as exc:
            raise InputError(f"{where}: {exc}") from None
        ctx.stats.update(info)
        ctx.stats["exposure_times"] = [float(t) for t in times]
        if info["pixels_saturated_everywhere"]:
            ctx.warn(f"{info['pixels_saturated_everywhere']} pixels are saturated even in the shortest bracket "
                     "(their radiance is a lower bound): add a shorter exposure")
        meta = {k: v for k, v in images[0].meta.items() if k not in ("colorspace", "srgb", "bits", "exposure_time")}
        meta.update({"colorspace": "linear", "merged_from": len(images)})
        x = np.arange(mg.LEVELS) / (mg.LEVELS - 1)
        response = Curve(x, curve, {"kind": "camera_response", "response": params["response"],
                                    "x_label": "code value", "y_label": "relative exposure"})
        return {"image": Image(image, meta), "response": response}

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): per output pixel ~45 floats (weights, radiance sums, log codes,
        output) plus 9 per bracket (its code values and sample), plus the response solver's
        fixed-size system (<= 2 MiB)."""
        from nodeibl.peaks import MIB, image_size

        sizes = [s for s in (image_size(im) for im in inputs.get("images") or []) if s is not None]
        if not sizes:
            return 0
        h, w, _c = sizes[0]
        return h * w * (180 + 36 * len(sizes)) + 2 * MIB

    @staticmethod
    def _times(where: str, images: list[Image], text: str) -> list[float]:
        if text.strip():
            try:
                times = mg.parse_times(text)
            except ValueError as exc:
                raise InputError(f"{where}.exposure_times: {exc}") from None
            if len(times) != len(images):
                raise InputError(f"{where}.exposure_times: {len(times)} times for {len(images)} images")
            return times
        times = []
        for i, im in enumerate(images):
            t = im.meta.get("exposure_time")
            if not t:
                name = im.meta.get("path", f"image {i}")
                raise InputError(f"{where}: {name} has no EXIF ExposureTime; set exposure_times")
            times.append(float(t))
        # brackets that also change aperture or ISO: the sensor's exposure goes as t * ISO / N^2
        # (relative to the first image, so a pure time bracket keeps its seconds)
        first = images[0].meta
        if all(im.meta.get("f_number") and im.meta.get("iso") for im in images):
            times = [t * (im.meta["iso"] / first["iso"]) * (first["f_number"] / im.meta["f_number"]) ** 2
                     for t, im in zip(times, images, strict=True)]
        return times
