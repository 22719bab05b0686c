"""Shared pieces of the nodes' peak-memory estimates.

A node type's `peak_bytes(params, inputs)` static method says, before `compute` allocates anything,
about how many bytes its outputs and temporaries will hold at their peak; the scheduler refuses the
node with that estimate and the `--memory-limit` when it is over (scheduler.Engine._check_peak).
Each estimate is calibrated with tracemalloc (tests/test_trust_peaks.py: peak <= 1.1 x estimate <=
8 x peak). GPU passes are counted by the host arrays they read back; their textures live in the GL
driver (video memory, or llvmpipe's heap), which the limit does not cover.
"""

from __future__ import annotations

from typing import Any

import numpy as np

KIB = 1024
MIB = 1024 * KIB


def image_size(value: Any) -> tuple[int, int, int] | None:
    """(height, width, channels) of an Image input, or None when it is missing (compute reports that)."""
    pixels = getattr(value, "pixels", None)
    if not isinstance(pixels, np.ndarray) or pixels.ndim != 3:
        return None
    h, w, c = pixels.shape
    return int(h), int(w), int(c)


def gpu_planned(params: dict[str, Any], h: int, w: int) -> bool:
    """Whether a tone node will take its GPU path (else the numpy reference, which holds more):
    `backend` gpu, OpenGL available and the image within the texture limit -- the test `_use_gpu`
    makes next, so the estimate follows the path compute takes."""
    if params.get("backend") != "gpu":
        return False
    from .algo.gpu_image import max_texture_size
    from .gl import GLUnavailable

    try:
        return max(h, w) <= max_texture_size()
    except GLUnavailable:
        return False


def check_limit(need: int, limit: int | None) -> None:
    """Refuse, as the scheduler does, work whose estimate is over the memory limit; for nodes that
    learn their size inside compute (an OBJ file's size needs the graph folder to resolve)."""
    if limit is not None and need > limit:
        from .errors import InputError

        raise InputError(f"would need about {need / 2**30:.2f} GiB at its peak (estimate), more than "
                         f"the {limit / 2**30:.2f} GiB memory limit (--memory-limit)")
