"""The viewer's display resolution (Nuke's viewer downscale): a big image is evaluated for the viewer
at the resolution it is displayed at, chosen from the viewport's size and zoom, and at full resolution
once the user zooms in to need it (1:1 or closer). An 8K lat-long in a 1200 px wide viewer never
needs 33 Mpx of S-curve: at 1/4 it is 2 Mpx.

A display-resolution result is the viewed node's own compute on its image inputs box-filtered by the
factor (`proxy.box_down`, the same path as the drag-time proxy, so nodes with global statistics see
the same image they would at full resolution, only smaller). It is never put in the engine's cache:
writes (`Save`, `nodeibl run`) and phase two's other nodes still get full-resolution results, and the
readout at 1:1 reads full-resolution pixels. Pure Python (no Qt): the worker thread runs it.
"""

from __future__ import annotations

import time
import weakref
from dataclasses import dataclass
from typing import Any

from nodeibl.context import CancelToken
from nodeibl.datatypes import Image
from nodeibl.errors import Cancelled, NodeiblError
from nodeibl.graph import Graph
from nodeibl.scheduler import CACHED, COMPUTED, Engine, NodeReport

from . import proxy

DISPLAY_MIN_PX = 4 * 1024 * 1024  # frames up to 2048² are always evaluated in full (tens of ms)
ZOOM_SETTLE_MS = 80  # a zoom asks for another display resolution once the wheel rests this long
FIT_MARGIN = 0.96  # the canvas's fit leaves this much of the view to the image (ui/canvas.py)


@dataclass(frozen=True)
class Zoom:
    """The viewer's state a display resolution depends on: device pixels per frame pixel now
    (`scale`), the canvas size in device pixels and the frame size (w, h) the scale refers to."""

    scale: float
    view: tuple[int, int]
    frame: tuple[int, int]

    def scale_for(self, full: tuple[int, int]) -> float:
        """The scale a frame of size `full` will be shown at: today's, or the fit the canvas makes
        when a frame of another size arrives (a newly viewed node)."""
        if full == self.frame and self.scale > 0:
            return self.scale
        return fit_scale(full, self.view)


def fit_scale(full: tuple[int, int], view: tuple[int, int]) -> float:
    w, h = full
    if w <= 0 or h <= 0 or view[0] <= 0 or view[1] <= 0:
        return 1.0
    return min(view[0] / w, view[1] / h) * FIT_MARGIN


def factor_for(full: tuple[int, int], zoom: Zoom | None, min_px: int | None = None) -> int:
    """The display-resolution factor of a frame of size `full`: the largest power of two that keeps
    at least one evaluated pixel per device pixel (so nothing visible is lost), 1 for frames of at
    most `min_px` pixels or a zoom of 1:1 or closer. Powers of two: a small zoom step keeps the
    factor (and the box-filtered inputs already made)."""
    w, h = full
    if zoom is None or w * h <= (DISPLAY_MIN_PX if min_px is None else min_px):
        return 1
    s = zoom.scale_for(full)
    f = 1
    while 2 * f * s <= 1.0 + 1e-9 and w // (2 * f) >= 1 and h // (2 * f) >= 1:
        f *= 2
    return f


def scalable(graph: Graph, nid: str | None) -> bool:
    """Whether `nid` can be shown at display resolution: an image node with an image input."""
    node = graph.nodes.get(nid) if nid else None
    return (node is not None and proxy.can_proxy(graph, nid) and bool(node.cls.outputs)
            and node.cls.outputs[0].type == "image")


def evaluate_display(engine: Engine, graph: Graph, nid: str, token: CancelToken, zoom: Zoom,
                     reports: dict[str, Any] | None = None) -> tuple[Any, int, tuple[int, int]] | None:
    """(the viewed node's first output at display resolution, the factor, the full frame (w, h) it
    stands for), or None when full resolution is wanted or the node has no display resolution (no
    image input, muted, an output that is not its input shrunk: a node with its own size params);
    the caller then evaluates at full resolution."""
    if not scalable(graph, nid):
        return None
    got = proxy.evaluate_shrunk(engine, graph, nid, token,
                                lambda images: factor_for((images[0].width, images[0].height), zoom), reports)
    if got is None:
        return None
    value, factor, full = got
    if not isinstance(value, Image) or (value.width, value.height) != (full[0] // factor, full[1] // factor):
        return None
    return value, factor, full


@dataclass
class Shown:
    """A display-resolution result: the value, its factor, the full frame and the node's report."""

    value: Any
    factor: int
    full: tuple[int, int]
    report: NodeReport


class DisplayResults:
    """What the viewer was given, per node: the display-resolution result last made (reused while
    its cache key and factor hold: a wipe toggle or phase change costs nothing) and the key of the
    full-size result last shown, so a superseded full-size result leaves the engine's memory cache
    (at 8K each is 1x the decoded probe; the undo of a tone move recomputes at display resolution)."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._made: dict[str, tuple[str, Shown]] = {}  # node id -> (its cache key, the result)
        self._full: dict[str, str] = {}  # node id -> key of the big full-size result last shown
        self._full_px: dict[str, weakref.ref] = {}  # node id -> its pixels (who still holds them?)
        self._small: set[str] = set()  # nodes whose last full-size result was small (no display res)
        self._graph_ids: frozenset[str] = frozenset()  # the node ids of the graph `_small` is about

    def get(self, graph: Graph, nid: str, zoom: Zoom | None, token: CancelToken,
            reports: dict[str, NodeReport]) -> Shown | None:
        """`nid` at display resolution for `zoom`, or None: evaluate it at full resolution."""
        ids = frozenset(graph.nodes)
        if ids != self._graph_ids:  # another graph (or nodes added/removed): look at every node again
            self._small.clear()
            self._graph_ids = ids
        if zoom is None or nid in self._small or not scalable(graph, nid):
            return None  # (a node last shown small is not looked at again: 1 ms a move at 1024²)
        try:
            return self._get(graph, nid, zoom, token, reports)
        except Cancelled:
            raise
        except Exception:  # noqa: BLE001 - a cycle, a failing node: the full evaluation reports it
            return None

    def _get(self, graph: Graph, nid: str, zoom: Zoom, token: CancelToken,
             reports: dict[str, NodeReport]) -> Shown | None:
        key = self.engine.plan(graph, [nid]).keys[nid]
        made = self._made.get(nid)
        if made is not None and made[0] == key:
            old = made[1]
            if factor_for(old.full, zoom) == 1:
                return None  # zoomed in to need full resolution
            if factor_for(old.full, zoom) == old.factor:
                self.supersede(graph, nid, key)
                return Shown(old.value, old.factor, old.full, NodeReport(CACHED, key=key, stats=dict(old.report.stats)))
        t0 = time.perf_counter()
        upstream = sum(r.seconds for r in reports.values())
        got = evaluate_display(self.engine, graph, nid, token, zoom, reports)
        if got is None:  # zoomed in to need full resolution, an upstream failed, or no display res
            return None
        value, factor, full = got
        seconds = time.perf_counter() - t0 - (sum(r.seconds for r in reports.values()) - upstream)
        rep = NodeReport(COMPUTED, seconds, value.pixels.nbytes, key=key,
                         stats={"viewer_resolution": f"1/{factor} ({value.width}x{value.height})"})
        shown = Shown(value, factor, full, rep)
        self._made[nid] = (key, shown)
        self.supersede(graph, nid, key)
        return shown

    def full_key(self, nid: str) -> str | None:
        """The key of the big full-size result of `nid` last shown, if any."""
        return self._full.get(nid)

    def full_pixels(self, nid: str) -> weakref.ref | None:
        """A weak reference to the pixels of the big full-size result of `nid` last shown: the
        evaluator waits for it to die before computing its successor at 1:1."""
        return self._full_px.get(nid)

    def shown_full(self, graph: Graph, nid: str, key: str, value: Any) -> None:
        """A full-resolution result of `nid` is shown: drop the big one shown before if superseded."""
        self.supersede(graph, nid, key)
        big = isinstance(value, Image) and value.width * value.height > DISPLAY_MIN_PX
        if big:
            self._full[nid] = key
            self._full_px[nid] = weakref.ref(value.pixels)
        if big or not isinstance(value, Image):
            self._small.discard(nid)
        else:
            self._small.add(nid)

    def supersede(self, graph: Graph, nid: str, key: str) -> None:
        old = self._full.get(nid)
        if old is None or old == key:
            return
        del self._full[nid]
        self._full_px.pop(nid, None)
        try:  # another node with the same inputs and params may still use that result
            live = set(self.engine.plan(graph, list(graph.nodes)).keys.values())
        except NodeiblError:
            live = set()
        if old not in live:
            self.engine.memory.discard(old)

    def keep_only(self, nids: set[str]) -> None:
        """Forget the display results of nodes no longer viewed (they are small, but not free)."""
        for nid in [n for n in self._made if n not in nids]:
            del self._made[nid]
        self._small &= nids
