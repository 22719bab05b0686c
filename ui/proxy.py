"""Interactive proxy: while a slider is dragged, the viewed node is recomputed on its image inputs
box-filtered down to at most PROXY_PX on the long side (the upstream results come from the engine's
cache, untouched), and the viewer stretches that result over the full-size frame. When the drag ends
the editor asks for the full-resolution result, which replaces it. Proxy results are never cached.

Like Nuke's proxy mode or Blender's viewport resolution divider, this keeps a drag fluid on a large
render; nodes whose parameters are in pixels (blur radii) look slightly different at the proxy size
until the full result lands, which is why the viewer labels it.
"""

from __future__ import annotations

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
    """Mean of factor x factor blocks (edges cropped to whole blocks); metadata kept. Summed from
    strided views (a reshape-mean is 5x slower on a 1024² RGBA image)."""
    p = image.pixels
    h, w = (p.shape[0] // factor) * factor, (p.shape[1] // factor) * factor
    if factor > 4:  # an 8K probe (factor 22): one pass a block row, not factor² strided passes
        out = np.empty((h // factor, w // factor, p.shape[2]), np.float32)
        for i in range(h // factor):
            blk = p[i * factor:(i + 1) * factor, :w].reshape(factor, w // factor, factor, p.shape[2])
            out[i] = blk.sum(axis=(0, 2), dtype=np.float32)
        out *= np.float32(1.0 / (factor * factor))
        return Image(out, dict(image.meta))
    acc = np.zeros((h // factor, w // factor, p.shape[2]), np.float32)
    for dy in range(factor):
        for dx in range(factor):
            acc += p[dy:h:factor, dx:w:factor]
    acc *= np.float32(1.0 / (factor * factor))
    return Image(acc, dict(image.meta))


_shrunk: dict[tuple[str, str, int], Image] = {}  # (source key, port, factor) -> proxy input, last drag only


def can_proxy(graph: Graph, nid: str) -> bool:
    node = graph.nodes.get(nid)
    return (node is not None and not node.mute and node.cls.cacheable
            and any(p.type == "image" for p in node.cls.inputs))


def evaluate_proxy(engine: Engine, graph: Graph, nid: str, token: CancelToken
                   ) -> tuple[Any, int, tuple[int, int]] | None:
    """(the viewed node's first output computed on shrunk image inputs, the factor, the full size
    (w, h) it stands for), or None when there is nothing to shrink or an input is missing (the
    caller then evaluates normally)."""
    if not can_proxy(graph, nid):
        return None
    node = graph.nodes[nid]
    sources = sorted({e.src for e in graph.edges_into(nid)})
    if not sources:
        return None
    ev = engine.evaluate(graph, sources, cancel=token)
    factor = 1
    try:
        inputs = engine.gather_inputs(graph, node, node.cls, graph.edges_into(nid), ev.values)
    except (NodeiblError, KeyError):  # an upstream failed or passes nothing: the normal path reports it
        return None
    images = [v for vs in inputs.values() for v in (vs if isinstance(vs, list) else [vs]) if isinstance(v, Image)]
    if images:
        factor = max(shrink_factor(im) for im in images)
    if factor == 1:
        return None
    full = (images[0].width, images[0].height)

    keys = {(e.src, e.src_port): ev.reports[e.src].key for e in graph.edges_into(nid)}
    fresh: dict[tuple[str, str, int], Image] = {}

    def shrink(v: Any, ref: tuple[str, str]) -> Any:
        if not isinstance(v, Image):
            return v
        k = (keys.get(ref, ""), ref[1], factor)
        fresh[k] = _shrunk.get(k) or box_down(v, factor)  # the upstream does not change during a drag
        return fresh[k]

    small: dict[str, Any] = {}
    for port in node.cls.inputs:
        refs = [(e.src, e.src_port) for e in graph.edges_into(nid, port.name)]
        v = inputs[port.name]
        small[port.name] = [shrink(x, r) for x, r in zip(v, refs, strict=True)] if isinstance(v, list) else \
            (shrink(v, refs[0]) if refs else v)
    _shrunk.clear()
    _shrunk.update(fresh)
    ctx = ComputeContext(nid, node.type, graph.base_dir, token, None, engine.memory_limit)
    outs = node.cls().compute(ctx, small, node.effective_params())
    if not isinstance(outs, dict) or not outs:
        return None
    return node.cls.first_output(outs), factor, full
