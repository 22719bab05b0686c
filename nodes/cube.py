"""Cube-map conversions: any probe layout to a cube (CrossToCube) and a cube back to an image."""

from __future__ import annotations

from typing import Any

from nodeibl.algo import layouts
from nodeibl.datatypes import Cube, Image
from nodeibl.params import Enum, Int, Vec3
from nodeibl.registry import Input, NodeType, Output, register

_FILTER_DOC = ("bilinear: sample each texel centre; area: solid-angle-weighted box average of every "
               "source pixel in a texel (no aliasing when shrinking a lot); auto: area when each texel "
               "covers ~3x3 source pixels or more, else bilinear")


@register
class CrossToCube(NodeType):
    type_name = "CrossToCube"
    # 2: `area` sums its runs band by band into float64 totals (same result to ~2e-7); 3: the compiled
    # kernels (nodeibl/_kernels.c) when built: the same texels, float32 coordinates rounded differently (~1e-5)
    version = 3
    #: numpy/OpenImageIO/the GIL-free kernels only, no GL, no shared state: the engine may run it on a worker
    #: thread (nodeibl.dispatch)
    threadsafe = True
    category = "IBL"
    doc = ("Turn a light probe (lat-long, vertical/horizontal cross, angular map, mirror ball or 6:1 strip) "
           "into a cube map in OpenGL face order (docs/conventions.md), optionally turning the environment.")
    inputs = (Input("image", "image", "the probe"),)
    outputs = (Output("cube", "cube", "faces +X,-X,+Y,-Y,+Z,-Z"),)
    params = (
        Enum("layout", "auto", ("auto", "latlong", "vertical_cross", "horizontal_cross", "angular", "strip",
                                "mirror_ball"),
             "layout of the input; auto decides from the aspect ratio (2:1, 3:4, 4:3, 1:1 = angular, 6:1); "
             "mirror_ball: a chrome-ball photograph cropped to the ball (r = sin(theta/2))"),
        Int("size", 0, "face size in texels; 0 keeps the source's resolution", min=0, max=8192,
            soft_max=2048),
        Enum("filter", "auto", ("auto", "bilinear", "area"), _FILTER_DOC),
        Vec3("rotation", [0.0, 0.0, 0.0], "turn the environment: [yaw, pitch, roll] degrees, yaw about +Y "
             "(counter-clockwise seen from above), then pitch about +X, then roll about -Z; applied while "
             "resampling (no second filtering)", soft_min=-180.0, soft_max=180.0),
    )

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Faces + a direction per texel + a sampling temporary, plus copies of the source for the
        angular splat and the cross/strip cells, plus the `area` pass's float64 totals (weight and
        channels per texel) (measured; the scheduler checks it first)."""
        image = inputs["image"]
        try:
            layout = params["layout"]
            layout = layouts.detect_layout(image.width, image.height) if layout == "auto" else layout
            n = params["size"] or layouts.native_face_size(layout, image.width, image.height)
        except ValueError:
            return 0  # compute() reports the bad layout
        source = image.width * image.height * image.channels * 4
        extra = {"latlong": 0, "angular": 6 * source}.get(layout, 2 * source)
        return 6 * n * n * (4 * (2 * image.channels + 3) + 8 * (image.channels + 1)) + extra

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        image: Image = inputs["image"]
        layout = params["layout"]
        if layout == "auto":
            layout = layouts.detect_layout(image.width, image.height)
            ctx.warn(f"layout auto: {image.width}x{image.height} read as {layout}")
        rotation = params.get("rotation", [0.0, 0.0, 0.0])
        faces, info = layouts.image_to_cube(image.pixels, layout, params["size"], params["filter"],
                                            layouts.rotation_matrix(*rotation) if any(rotation) else None,
                                            progress=lambda f: ctx.progress(0.95 * f, "area average"))
        ctx.stats.update(info)
        if any(rotation):
            ctx.stats["rotation"] = [float(v) for v in rotation]
        if params["layout"] == "auto":
            ctx.stats["layout_detected"] = True
        return {"cube": Cube(faces, meta={**image.meta, "source_layout": layout})}


@register
class CubeToImage(NodeType):
    type_name = "CubeToImage"
    category = "IBL"
    doc = "Lay a cube map out as a lat-long, a vertical or horizontal cross, an angular map or a mirror ball."
    inputs = (Input("cube", "cube"),)
    outputs = (Output("image", "image"),)
    params = (
        Enum("layout", "latlong", ("latlong", "vertical_cross", "horizontal_cross", "angular", "mirror_ball"),
             "layout of the output image"),
        Int("width", 0, "output width in pixels (crosses: a multiple of 3 or 4); 0 keeps the cube's "
            "resolution", min=0, max=16384, soft_max=4096),
        Enum("filter", "auto", ("auto", "bilinear", "area"), _FILTER_DOC),
    )

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """The image + directions + sampling temporaries per pixel (measured: lat-long and angular
        keep ~8-12 floats per channel per pixel alive; the scheduler checks it first)."""
        cube = inputs["cube"]
        layout = params["layout"]
        w = params["width"] or default_width(layout, cube.size)
        h = {"latlong": w // 2, "vertical_cross": w * 4 // 3, "horizontal_cross": w * 3 // 4}.get(layout, w)
        c = cube.faces.shape[-1]
        per_pixel = 2 * c + 3 if "cross" in layout else 12 * c + 4
        return w * h * 4 * per_pixel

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
    return {"latlong": 4 * n, "vertical_cross": 3 * n, "horizontal_cross": 4 * n, "angular": 4 * n,
            "mirror_ball": 4 * n}[layout]
