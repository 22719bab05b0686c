"""Interactive proxy: while a slider is dragged, the viewed node is recomputed on its image inputs
box-filtered down to at most PROXY_PX on the long side (the upstream results come from the engine's
cache, untouched), and the viewer stretches that result over the full-size frame. When the drag ends
the editor asks for the full-resolution result, which replaces it. Proxy results are never cached.

Like Nuke's proxy mode or Blender's viewport resolution divider, this keeps a drag fluid on a large
render; nodes whose parameters are in pixels (blur radii) look slightly different at the proxy size
until the full result lands, which is why the viewer labels it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from nodeibl.context import CancelToken, ComputeContext
from nodeibl.datatypes import Image
from nodeibl.errors import NodeiblError
from nodeibl.graph import Graph
from nodeibl.scheduler import Engine

PROXY_PX = 384


def shrink_factor(image: Image, limit: int = PROXY_PX) -> int:
    return max(1, -(-max(image.width, image.height) // limit))


def box_down(image: Image, factor: int) -> Image:
    """Mean of factor x factor blocks (edges cropped to whole blocks); metadata kept. Why two paths:
    for factor 2 the sum of strided views is fastest (a reshape-mean is 5x slower at 1024² RGBA);
    from 3 on, each block row is summed down its rows (contiguous adds) and then across its
    columns: 0.19 s for an 8K probe at factor 4, where one strided pass per block took 0.32 s."""
    p = image.pixels
    h, w = (p.shape[0] // factor) * factor, (p.shape[1] // factor) * factor
    c = p.shape[2]
    if factor >= 3:
        out = np.empty((h // factor, w // factor, c), np.float32)
        acc = np.empty((w, c), np.float32)
        for i in range(h // factor):
            np.add.reduce(p[i * factor:(i + 1) * factor, :w], axis=0, out=acc, dtype=np.float32)
            np.add.reduce(acc.reshape(w // factor, factor, c), axis=1, out=out[i])
        out *= np.float32(1.0 / (factor * factor))
        return Image(out, dict(image.meta))
    acc = np.zeros((h // factor, w // factor, c), np.float32)
    for dy in range(factor):
        for dx in range(factor):
            acc += p[dy:h:factor, dx:w:factor]
    acc *= np.float32(1.0 / (factor * factor))
    return Image(acc, dict(image.meta))


# (source key, port, factor) -> shrunk input, for the sources the last call read and its factor and the
# one used before (the drag proxy's and the viewer's display resolution alternate on one upstream)
_shrunk: dict[tuple[str, str, int], Image] = {}
_factors: list[int] = []  # the factors kept, the latest last
KEEP_FACTORS = 2


def can_proxy(graph: Graph, nid: str) -> bool:
    node = graph.nodes.get(nid)
    return (node is not None and not node.mute and node.cls.cacheable
            and any(p.type == "image" for p in node.cls.inputs))


def evaluate_proxy(engine: Engine, graph: Graph, nid: str, token: CancelToken
                   ) -> tuple[Any, int, tuple[int, int]] | None:
    """(the viewed node's first output computed on shrunk image inputs, the factor, the full size
    (w, h) it stands for), or None when there is nothing to shrink or an input is missing (the
    caller then evaluates normally)."""
    return evaluate_shrunk(engine, graph, nid, token, lambda images: max(shrink_factor(im) for im in images))


def evaluate_shrunk(engine: Engine, graph: Graph, nid: str, token: CancelToken,
                    factor_of: Callable[[list[Image]], int], reports: dict[str, Any] | None = None
                    ) -> tuple[Any, int, tuple[int, int]] | None:
    """`nid`'s first output computed on its image inputs box-filtered by `factor_of(those images)`
    (the upstream results come from the engine, which runs only what changed), the factor and the
    full size (w, h) of its first image input; None when the factor is 1, nothing is an image or an
    input is missing. The shrunk inputs are kept for the next call on the same upstream results.
    `reports` (optional) receives the upstream nodes' reports (what ran, what was cached)."""
    if not can_proxy(graph, nid):
        return None
    node = graph.nodes[nid]
    sources = sorted({e.src for e in graph.edges_into(nid)})
    if not sources:
        return None
    ev = engine.evaluate(graph, sources, cancel=token)
    if reports is not None:
        reports.update(ev.reports)
    try:
        inputs = engine.gather_inputs(graph, node, node.cls, graph.edges_into(nid), ev.values)
    except (NodeiblError, KeyError):  # an upstream failed or passes nothing: the normal path reports it
        return None
    images = [v for vs in inputs.values() for v in (vs if isinstance(vs, list) else [vs]) if isinstance(v, Image)]
    factor = factor_of(images) if images else 1
    if factor == 1:
        return None
    full = (images[0].width, images[0].height)

    keys = {(e.src, e.src_port): ev.reports[e.src].key for e in graph.edges_into(nid)}
    used = set(keys.values())

    def shrink(v: Any, ref: tuple[str, str]) -> Any:
        if not isinstance(v, Image):
            return v
        k = (keys.get(ref, ""), ref[1], factor)
        if k not in _shrunk:  # the upstream does not change during a drag or a zoom
            _shrunk[k] = box_down(v, factor)
        return _shrunk[k]

    if factor in _factors:
        _factors.remove(factor)
    _factors.append(factor)
    del _factors[:-KEEP_FACTORS]
    for k in [k for k in _shrunk if k[0] not in used or k[2] not in _factors]:  # superseded ones
        del _shrunk[k]
    small: dict[str, Any] = {}
    for port in node.cls.inputs:
        refs = [(e.src, e.src_port) for e in graph.edges_into(nid, port.name)]
        v = inputs[port.name]
        small[port.name] = [shrink(x, r) for x, r in zip(v, refs, strict=True)] if isinstance(v, list) else \
            (shrink(v, refs[0]) if refs else v)
    ctx = ComputeContext(nid, node.type, graph.base_dir, token, None, engine.memory_limit)
    outs = node.cls().compute(ctx, small, node.effective_params())
    if not isinstance(outs, dict) or not outs:
        return None
    return node.cls.first_output(outs), factor, full


def shrunk_bytes() -> int:
    """Bytes the kept shrunk inputs hold (the tests check superseded ones leave)."""
    return sum(im.pixels.nbytes for im in _shrunk.values())
