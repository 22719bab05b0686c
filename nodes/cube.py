"""Cube-map conversions: any probe layout to a cube (CrossToCube) and a cube back to an image."""

from __future__ import annotations

from typing import Any

from nodeibl.algo import layouts
from nodeibl.datatypes import Cube, Image
from nodeibl.params import Enum, Int
from nodeibl.registry import Input, NodeType, Output, register

_FILTER_DOC = ("bilinear: sample each texel centre; area: solid-angle-weighted box average of every "
               "source pixel in a texel (no aliasing when shrinking a lot); auto: area when each texel "
               "covers ~3x3 source pixels or more, else bilinear")


@register
class CrossToCube(NodeType):
    type_name = "CrossToCube"
    category = "IBL"
    doc = ("Turn a light probe (lat-long, vertical/horizontal cross, angular map or 6:1 strip) into a cube "
           "map in OpenGL face order (docs/conventions.md).")
    inputs = (Input("image", "image", "the probe"),)
    outputs = (Output("cube", "cube", "faces +X,-X,+Y,-Y,+Z,-Z"),)
    params = (
        Enum("layout", "auto", ("auto", "latlong", "vertical_cross", "horizontal_cross", "angular", "strip"),
             "layout of the input; auto decides from the aspect ratio (2:1, 3:4, 4:3, 1:1, 6:1)"),
        Int("size", 0, "face size in texels; 0 keeps the source's resolution", min=0, max=8192,
            soft_max=2048),
        Enum("filter", "auto", ("auto", "bilinear", "area"), _FILTER_DOC),
    )

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        image: Image = inputs["image"]
        layout = params["layout"]
        if layout == "auto":
            layout = layouts.detect_layout(image.width, image.height)
            ctx.warn(f"layout auto: {image.width}x{image.height} read as {layout}")
        faces, info = layouts.image_to_cube(image.pixels, layout, params["size"], params["filter"],
                                            progress=lambda f: ctx.progress(0.95 * f, "area average"))
        ctx.stats.update(info)
        if params["layout"] == "auto":
            ctx.stats["layout_detected"] = True
        return {"cube": Cube(faces, meta={**image.meta, "source_layout": layout})}


@register
class CubeToImage(NodeType):
    type_name = "CubeToImage"
    category = "IBL"
    doc = "Lay a cube map out as a lat-long, a vertical or horizontal cross, or an angular map."
    inputs = (Input("cube", "cube"),)
    outputs = (Output("image", "image"),)
    params = (
        Enum("layout", "latlong", ("latlong", "vertical_cross", "horizontal_cross", "angular"),
             "layout of the output image"),
        Int("width", 0, "output width in pixels (crosses: a multiple of 3 or 4); 0 keeps the cube's "
            "resolution", min=0, max=16384, soft_max=4096),
        Enum("filter", "auto", ("auto", "bilinear", "area"), _FILTER_DOC),
    )

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        cube: Cube = inputs["cube"]
        layout = params["layout"]
        width = params["width"] or default_width(layout, cube.size)
        try:
            pixels = layouts.cube_to_image(cube.faces, layout, width, params["filter"])
        except ValueError as exc:
            raise ValueError(f"CubeToImage.width: {exc}") from exc
        ctx.stats.update({"layout": layout, "face_size": cube.size,
                          "output": f"{pixels.shape[1]}x{pixels.shape[0]}"})
        return {"image": Image(pixels, meta=dict(cube.meta))}


def default_width(layout: str, n: int) -> int:
    """Width that keeps the cube's resolution: 4n for lat-long (90 degrees = n pixels), cells of n."""
    return {"latlong": 4 * n, "vertical_cross": 3 * n, "horizontal_cross": 4 * n, "angular": 4 * n}[layout]
