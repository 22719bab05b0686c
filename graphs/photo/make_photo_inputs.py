"""Regenerate the synthetic photographs of graphs/photo_to_render.json (run from the repository root).

A chrome ball photographed in the Pisa courtyard: the bundled probe seen as a mirror ball
(r = sin(theta/2), docs/conventions.md), 160x160, shot seven times two stops apart through a made-up
non-sRGB camera curve (nodeibl.algo.merge.filmic_response), 8-bit PNG with EXIF ExposureTime,
FNumber and ISO, as a camera would write them.

    python graphs/photo/make_photo_inputs.py
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio

from nodeibl.algo import cubemap as cm
from nodeibl.algo import layouts
from nodeibl.algo.merge import synthetic_brackets
from nodeibl.io.atomic import atomic_path
from nodeibl.io.images import read_image

HERE = Path(__file__).resolve().parent
TIMES = [2.0 ** (2 * j) / 64 for j in range(-3, 4)]  # 1/4096 s ... 1 s, two stops apart
WIDTH = 160


def main() -> None:
    probe, _ = read_image(HERE.parent / "probes" / "pisa.hdr", 1 << 30)
    dirs, inside = layouts.mirror_ball_directions(WIDTH)
    ball = cm.sample_latlong(probe[:, :, :3], dirs.astype(np.float32))
    ball[~inside] = 0.0  # the black surround of a cropped ball photograph
    for i, (t, shot) in enumerate(zip(TIMES, synthetic_brackets(ball, TIMES, key=0.25 * 64), strict=True)):
        path = HERE / f"ball_{i}.png"
        spec = oiio.ImageSpec(WIDTH, WIDTH, 3, oiio.UINT8)
        spec.attribute("ExposureTime", float(t))
        spec.attribute("FNumber", 8.0)
        spec.attribute("Exif:PhotographicSensitivity", 100)
        with atomic_path(path) as tmp:
            out = oiio.ImageOutput.create(str(tmp))
            if out is None or not out.open(str(tmp), spec) or not out.write_image(np.ascontiguousarray(shot)):
                raise SystemExit(f"{path}: {oiio.geterror()}")
            out.close()
        print(path.relative_to(HERE.parent.parent), f"{t:g} s", path.stat().st_size, "bytes")


if __name__ == "__main__":
    main()
