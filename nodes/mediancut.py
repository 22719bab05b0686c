"""MedianCut: a light probe as a few directional lights (Debevec 2005; Viriyothai & Debevec 2009)."""

from __future__ import annotations

from typing import Any

import numpy as np

from nodeibl.algo import cubemap, irradiance, mediancut, pyramid
from nodeibl.datatypes import Image, Lights
from nodeibl.errors import InputError
from nodeibl.params import Enum, Int
from nodeibl.registry import Input, NodeType, Output, register

from .convolve import check_one_source, latlong_pixels, one_source, rgb

#: face size of the irradiance check in the stats (E from the lights vs exact), and the source it
#: integrates: the pyramid level at most CHECK_SRC_WIDTH wide, merged into CHECK_SRC_ROWS rows of
#: luminance-centroid blocks (point lights need those centroids: 8^2 x 32 rows match 16^2 x 64 to 1e-4)
CHECK_SIZE = 8
CHECK_SRC_ROWS = 32
CHECK_SRC_WIDTH = 128
#: a cube input is resampled to a lat-long this many times its face size wide (at most MAX_WIDTH)
CUBE_WIDTH_FACTOR = 4
MAX_WIDTH = 4096


def lights_error(image: np.ndarray, directions: np.ndarray, colors: np.ndarray) -> float:
    """Relative RMS (solid-angle weighted) of sum color max(0, n.d) vs the exact irradiance on 8^2
    faces, from a small pyramid level of the probe: its cost does not grow with the probe."""
    out = cubemap.face_directions(CHECK_SIZE)
    small, _ = pyramid.reduce_to_width(image, CHECK_SRC_WIDTH)
    ref = irradiance.irradiance(*irradiance.latlong_source(small, CHECK_SRC_ROWS), out)
    est = irradiance.irradiance(directions, colors, out)
    return irradiance.relative_rms(est, ref, cubemap.texel_solid_angles(CHECK_SIZE))


@register
class MedianCut(NodeType):
    type_name = "MedianCut"
    #: numpy/OpenImageIO only, no GL, no shared state: the engine may run it on a worker thread (nodeibl.dispatch)
    threadsafe = True
    category = "IBL"
    doc = ("Sample a probe into directional lights of equal energy (median cut) or minimal spread "
           "(variance cut); each light carries sum L dw of its region, so they add up to the map.")
    inputs = (
        Input("image", "image", "a lat-long probe", optional=True),
        Input("cube", "cube", "or: a cube map (resampled to lat-long)", optional=True),
    )
    outputs = (
        Output("lights", "lights", "direction (energy centroid), colour sum L dw, pixel, region"),
        Output("overlay", "image", "the probe with region borders (green) and lights (red), at most "
               "overlay_width wide"),
    )
    params = (
        Int("count", 64, "number of lights (a power of two gives exactly Debevec's partition)",
            min=1, max=mediancut.MAX_COUNT, soft_max=1024),
        Enum("method", "median", mediancut.METHODS,
             "median: cut where the energy halves (Debevec 2005); variance: cut to minimise the larger "
             "half's spatial energy variance (Viriyothai & Debevec 2009)"),
        Int("overlay_width", 2048, "the overlay is the probe reduced (solid-angle-weighted blocks) to at most "
            "this width: a display copy, never a full-size one of a big probe", min=16, max=16384,
            soft_max=4096),
    )
    version = 2  # overlay at display size; cheaper, smaller irradiance check

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        return check_one_source(connected)

    def compute(self, ctx: Any, inputs: dict[str, Any], params: dict[str, Any]) -> dict[str, Any]:
        kind, value = one_source(self.type_name, inputs)
        if kind == "cube":
            width = min(MAX_WIDTH, max(8, CUBE_WIDTH_FACTOR * value.size))
            img = cubemap.cube_to_latlong(rgb(value.faces), width, "auto")
            ctx.stats["resampled_to"] = [width, width // 2]
        else:
            img = latlong_pixels(value, ctx, self.type_name)
        count = params["count"]
        try:  # median_cut checks the pixels in its first pass: `keep`-ed NaN/Inf cannot be cut
            res = mediancut.median_cut(img, count, params["method"],
                                       progress=lambda f: ctx.progress(0.6 * f, f"{params['method']} cut"),
                                       level_width=params["overlay_width"])
        except mediancut.NonFinitePixels:
            raise InputError(f"{self.type_name}: the probe holds non-finite pixels; load it with "
                             "HDRLoad nonfinite=repair") from None
        ctx.progress(0.7, "lights")
        if len(res.regions) < count:
            ctx.warn(f"{self.type_name}: only {len(res.regions)} regions fit a {img.shape[1]}x{img.shape[0]} map")
        h, w = img.shape[:2]
        ctx.stats["lights"] = len(res.regions)
        ctx.stats["method"] = params["method"]
        if ctx.diagnostics:
            rows = pyramid.row_solid_angles(h, w)
            total = rows @ img.sum(axis=1, dtype=np.float64)  # float64 row sums: no float64 copy
            ctx.stats["energy_ratio"] = [float(v) for v in res.colors.sum(axis=0) / np.where(total != 0, total, 1)]
            ctx.stats["irradiance_rel_rms_vs_exact"] = lights_error(img, res.directions, res.colors)
        meta = {"method": params["method"], "probe_size": [w, h],
                "pixel": "continuous lat-long pixel coordinates (u W, v H) of the direction"}
        lights = Lights(res.directions, res.colors, res.pixels, res.regions, meta)
        small, scale = res.level  # the overlay's display copy, read with the energy (at most overlay_width wide)
        regions = res.regions
        if scale != 1.0:
            regions = np.floor(res.regions * np.array([scale, small.shape[0] / h] * 2) + 1e-9).astype(np.int64)
            ctx.stats["overlay_size"] = [int(small.shape[1]), int(small.shape[0])]
        over = mediancut.overlay(small, regions, res.pixels * np.array([scale, small.shape[0] / h]))
        return {"lights": lights, "overlay": Image(over, {"source": "median cut overlay"})}


    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): ~2 floats per probe pixel (cut statistics, row sums) and ~3 per
        overlay pixel (the reduced probe and its drawing), a cube input's lat-long resample (~25
        floats per pixel while it samples), and a fixed ~4 MiB (the irradiance check, the light tables)."""
        from nodeibl.peaks import MIB, image_size

        image, cube = inputs.get("image"), inputs.get("cube")
        resample = 0
        if image is None and cube is not None:
            width = min(MAX_WIDTH, max(8, CUBE_WIDTH_FACTOR * cube.size))
            h, w = width // 2, width
            resample = 100 * h * w
        else:
            size = image_size(image)
            if size is None:
                return 0
            h, w, _c = size
        over = h * w if w <= params["overlay_width"] else h * w * (params["overlay_width"] / w) ** 2
        return int(8 * h * w + 12 * over + resample + 4 * MIB)
