"""Compare: how far an image is from a reference (e.g. RenderToFBO against PathTrace)."""

from __future__ import annotations

import numpy as np

from nodeibl.algo import compare as cmp
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.params import Enum, Float, Int
from nodeibl.registry import Input, NodeType, Output, register


@register
class Compare(NodeType):
    type_name = "Compare"
    category = "Composite"
    doc = ("Signed relative luminance error of `image` against `reference` as a heat map (white: equal, "
           "blue: darker, red: brighter, saturated at +-`scale`; near-black: not compared) and stats over the "
           "pixels both cover fully: mean, rms (per-pixel relative), luminance_ratio (sum of test / reference "
           "luminance), rms_normalized (RGB RMS / mean level), max_abs and the same per region of a grid. "
           "`map = flip` shows HDR-FLIP (pip flip-evaluator) instead and adds flip_mean.")
    inputs = (
        Input("image", "image", "the image under test (e.g. a RenderToFBO frame)"),
        Input("reference", "image", "the truth (e.g. a PathTrace of the same scene)"),
    )
    outputs = (Output("image", "image", "error map (linear), same size as the inputs"),)
    params = (
        Enum("map", "relative", ("relative", "flip"), "what the output shows: signed relative error or FLIP"),
        Float("scale", 0.1, "relative error shown fully saturated (0.1 = 10 %)", min=1e-4, max=100.0, soft_max=1.0),
        Float("coverage", 0.999, "alpha both images need for a pixel to count (images without alpha: all)",
              min=0.0, max=1.0),
        Int("grid", 3, "per-region stats over a grid x grid split of the frame", min=1, max=16),
        Float("ppd", 67.0, "FLIP: pixels per degree of visual angle", min=1.0, max=1000.0),
    )

    def compute(self, ctx, inputs, params):
        test, ref = inputs["image"], inputs["reference"]
        if test is None or ref is None:
            raise InputError(f"{'image' if test is None else 'reference'}: no image connected")
        if (test.width, test.height) != (ref.width, ref.height):
            raise InputError(f"reference: size {ref.width}x{ref.height} differs from image "
                             f"{test.width}x{test.height}")
        t, r = _rgba(test), _rgba(ref)
        err, stats = cmp.compare(t, r, params["coverage"], params["grid"])
        if stats["pixels"] == 0:
            ctx.warn("no pixel is covered by both images (coverage) with a positive reference: nothing compared")
        out = cmp.heat_map(err, params["scale"])
        if params["map"] == "flip":
            try:
                fmap, mean = cmp.flip(t, r, params["ppd"])
            except ImportError as e:
                raise InputError("map: 'flip' needs flip-evaluator (pip install flip-evaluator)") from e
            stats["flip_mean"] = mean
            out = np.repeat(fmap[..., None], 3, axis=2)
        ctx.stats.update(stats)
        return {"image": Image(out, {"encoding": "linear", "compare": params["map"]})}


def _rgba(img: Image) -> np.ndarray:
    """RGB plus the alpha channel when the image has one."""
    if img.channels == 4:
        return img.pixels
    if img.channels == 2:  # grey + alpha
        return np.concatenate([np.repeat(img.pixels[..., :1], 3, axis=2), img.pixels[..., 1:]], axis=2)
    return img.rgb
