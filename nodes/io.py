"""Input/output nodes: HDRLoad (read a probe or image), Save (write mid-graph, like Nuke's Write),
Constant (a flat colour image, e.g. a uniform environment)."""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.context import ComputeContext
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.io.images import READ_EXTS, write_image
from nodeibl.params import Color, Float, Int, Path
from nodeibl.registry import Input, NodeType, Output, register
from nodeibl.stats import image_stats


@register
class HDRLoad(NodeType):
    type_name = "HDRLoad"
    category = "Input"
    doc = "Read a Radiance .hdr, OpenEXR or LDR (PNG/JPEG, linearised from sRGB) image as float32 linear."
    outputs = (Output("image", "image", "linear RGB(A) radiance"),)
    params = (Path("path", "", "image file; relative paths resolve against the graph file's folder",
                   filters=tuple(sorted(READ_EXTS))),)

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        return [] if params["path"] else ["param 'path' is empty: choose an image file"]

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        from nodeibl.io.images import read_image

        if not params["path"]:
            raise InputError("param 'path' is empty: choose an image file")
        pixels, meta = read_image(ctx.resolve_path(params["path"]), ctx.memory_limit)
        meta["path"] = params["path"]
        if ctx.diagnostics:  # luminance range and mean: a few passes over the image, when asked
            ctx.stats.update(image_stats(pixels, dynamic_range=False))
        else:
            ctx.stats.update({"width": int(pixels.shape[1]), "height": int(pixels.shape[0]),
                              "channels": int(pixels.shape[2])})
        return {"image": Image(pixels, meta)}


@register
class Save(NodeType):
    type_name = "Save"
    category = "Output"
    doc = "Write the image to disk (atomically) and pass it through, so it can sit mid-graph."
    inputs = (Input("image", "image"),)
    outputs = (Output("image", "image", "the input, unchanged"),)
    params = (
        Path("path", "render.png", "output file: .png/.jpg (8-bit sRGB) or .hdr/.exr (float)",
             filters=(".png", ".jpg", ".hdr", ".exr")),
        Float("exposure", 0.0, "exposure in stops applied to the written file only", soft_min=-10, soft_max=10),
    )
    cacheable = False  # writing is its side effect: it must run whenever its output is requested
    bypass_input = "image"

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        if not params["path"]:
            raise InputError("param 'path' is empty")
        target = ctx.resolve_path(params["path"])
        image = inputs["image"]
        write_image(target, image.pixels, params["exposure"], image.meta.get("encoding") == "display")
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

    def compute(self, ctx: ComputeContext, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        rgb = np.asarray(params["color"], np.float32) * np.float32(params["intensity"])
        pixels = np.broadcast_to(rgb, (params["height"], params["width"], 3)).copy()
        return {"image": Image(pixels)}
