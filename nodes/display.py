"""DisplayTransform: an OpenColorIO display/view transform (ACES, AgX, Filmic ... views of any config).

The output is display-referred (meta "encoding" = "display", as the tone mappers mark it), so PNG
writers and the viewer show it as is instead of applying another sRGB curve.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo import ocio
from nodeibl.color import DISPLAY_ENCODING, as_rgb
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.params import String
from nodeibl.registry import Input, NodeType, Output, register


def _selection(node: str, params: dict[str, Any]) -> ocio.Selection:
    try:
        return ocio.resolve(params["config"], params["display"], params["view"], params["look"],
                            params["colorspace"])
    except ocio.OcioError as exc:
        raise InputError(f"DisplayTransform '{node}': {exc}") from None


@register
class DisplayTransform(NodeType):
    type_name = "DisplayTransform"
    category = "Tone"
    uses_gl = False
    bypass_input = "image"
    doc = ("OpenColorIO display/view transform (like Nuke's viewer process): colour space -> look -> "
           "display/view of the config. The result is display-referred (written and shown as is).")
    inputs = (Input("image", "image", "scene-linear float image (alpha passes through)"),)
    outputs = (Output("image", "image", "display-encoded values for the chosen display"),)
    params = (
        String("config", "", "OCIO config file or URI; blank: $OCIO if set, else ocio://default (the built-in "
                             "ACES config). The cache key holds this text, so set it explicitly for cached runs"),
        String("display", "", "display from the config (blank: its default display, e.g. 'sRGB - Display')"),
        String("view", "", "view of that display (blank: its default view, e.g. 'ACES 2.0 - SDR 100 nits (Rec.709)')"),
        String("look", "", "look(s) from the config applied before the view, comma-separated (blank: none)"),
        String("colorspace", ocio.DEFAULT_COLORSPACE,
               "colour space of the input: a colour space or role of the config (scene_linear is ACEScg in "
               "the built-in config; 'Linear Rec.709 (sRGB)' for sRGB-primaries probes)"),
    )

    @classmethod
    def choices(cls, param_name: str, params: dict[str, Any]) -> list[str] | None:
        """What the config offers for `display`, `view` (of the chosen display), `look` and
        `colorspace` (for the editor's drop-downs; "" first where blank means the config's default).
        Raises OcioError for a config that does not load."""
        if param_name not in ("display", "view", "look", "colorspace"):
            return None
        ch = ocio.choices(params.get("config", ""))
        if param_name == "display":
            return ["", *ch.displays]
        if param_name == "view":
            display = params.get("display", "") or ch.default_display
            return ["", *ch.views.get(display, ())]
        if param_name == "look":
            return ["", *ch.looks]
        return list(ch.colorspaces)

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        try:
            ocio.resolve(params.get("config", ""), params.get("display", ""), params.get("view", ""),
                         params.get("look", ""), params.get("colorspace", ocio.DEFAULT_COLORSPACE))
        except ocio.OcioError as exc:
            return [str(exc)]
        except ImportError:
            return ["OpenColorIO is not installed (pip install opencolorio)"]
        return []

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        img = inputs["image"]  # a required input: the engine has checked it is connected
        sel = _selection(ctx.node_id, params)
        px = img.pixels
        c = px.shape[2]
        rgb = as_rgb(px)
        bad = ~np.isfinite(rgb)
        if bad.any():
            ctx.warn(f"{int(bad.sum())} NaN/Inf values set to 0 before the display transform")
            rgb = np.where(bad, np.float32(0.0), rgb)
        ctx.stats["non_finite"] = int(bad.sum())
        ctx.progress(0.2, "OCIO display transform")
        try:
            out = ocio.apply(sel, rgb, progress=lambda f: ctx.progress(0.2 + 0.75 * f, "OCIO display transform"))
        except ocio.OcioError as exc:
            raise InputError(f"DisplayTransform '{ctx.node_id}': {exc}") from None
        if c < 3:
            out = out[:, :, :1]
        if c in (2, 4):
            out = np.concatenate([out, px[:, :, c - 1:]], axis=2)
        ctx.stats.update({"config": sel.config, "display": sel.display, "view": sel.view, "look": sel.look,
                          "colorspace": sel.colorspace})
        meta = {**img.meta, "encoding": DISPLAY_ENCODING,
                "ocio": {"config": sel.config, "display": sel.display, "view": sel.view, "look": sel.look}}
        return {"image": Image(out, meta)}


    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): the OCIO output (RGB float32) plus, for grey or alpha images, the
        RGB copy and the merged result."""
        from nodeibl.peaks import KIB, image_size

        size = image_size(inputs.get("image"))
        if size is None:
            return 0
        h, w, c = size
        return h * w * (20 if c == 3 else 36) + 64 * KIB
