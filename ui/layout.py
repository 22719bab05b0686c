"""Node geometry, the layered auto-layout and wire routing, without Qt.

The layout is Sugiyama's: layers from the longest path (sources pulled right next to their first
consumer), dummy nodes on edges that skip layers, barycenter sweeps to reduce crossings, then each
layer's nodes placed as near their neighbours' ports as the no-overlap constraint allows. Wires are
routed by `route()`: the usual S-curve when it touches no other node, else along a free horizontal
lane. The scene draws exactly these routes and the tests measure them, so "no wire under a node"
is checked on what the user sees.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import networkx as nx

from nodeibl.graph import Graph

NODE_W = 170.0
HEADER_H = 22.0
ROW_H = 18.0
FOOTER_H = 16.0
PORT_R = 5.5
THUMB_H = 56.0
THUMB_PAD = 6.0
LAYER_DX = 250.0  # column pitch: NODE_W plus an 80 px channel where wires change lanes
NODE_GAP = 36.0  # vertical space between nodes of one layer
DUMMY_H = 24.0  # the room a wire passing through a layer reserves
LANE_MARGIN = 9.0  # clearance between a routed wire and a node
SWEEPS = 24

Point = tuple[float, float]
Rect = tuple[float, float, float, float]  # x0, y0, x1, y1


@dataclass(frozen=True)
class Segment:
    """One cubic Bézier piece of a wire: start, two controls, end."""

    p0: Point
    c1: Point
    c2: Point
    p1: Point

    def sample(self, n: int = 24) -> list[Point]:
        pts = []
        for i in range(n + 1):
            t = i / n
            u = 1 - t
            x = u**3 * self.p0[0] + 3 * u * u * t * self.c1[0] + 3 * u * t * t * self.c2[0] + t**3 * self.p1[0]
            y = u**3 * self.p0[1] + 3 * u * u * t * self.c1[1] + 3 * u * t * t * self.c2[1] + t**3 * self.p1[1]
            pts.append((x, y))
        return pts


# ----------------------------------------------------------------------------------------- geometry


def node_rows(cls: type) -> int:
    return max(len(cls.inputs), len(cls.outputs), 1)


def node_height(cls: type, thumbnail: bool = True) -> float:
    """A node box's height; the layout reserves room for a thumbnail so results never cause overlaps."""
    return HEADER_H + ROW_H * node_rows(cls) + (THUMB_H + THUMB_PAD if thumbnail else 0.0) + FOOTER_H


def port_offset(index: int) -> float:
    """The y of a port's socket below the node's top."""
    return HEADER_H + ROW_H * (index + 0.5)


def port_point(graph: Graph, pos: dict[str, Point], nid: str, port: str, output: bool) -> Point:
    cls = graph.nodes[nid].cls
    ports = cls.outputs if output else cls.inputs
    index = next((i for i, p in enumerate(ports) if p.name == port), 0)
    x, y = pos[nid]
    return (x + (NODE_W if output else 0.0), y + port_offset(index))


def node_rect(pos: Point, height: float) -> Rect:
    return (pos[0], pos[1], pos[0] + NODE_W, pos[1] + height)


# ----------------------------------------------------------------------------------------- routing


def curve(a: Point, b: Point) -> Segment:
    """The plain horizontal S-curve from an output socket to an input socket."""
    dx = max(40.0, abs(b[0] - a[0]) * 0.5)
    return Segment(a, (a[0] + dx, a[1]), (b[0] - dx, b[1]), b)


def _hits(points: Iterable[Point], rects: list[Rect], margin: float = 0.0) -> bool:
    for x, y in points:
        for x0, y0, x1, y1 in rects:
            if x0 - margin < x < x1 + margin and y0 - margin < y < y1 + margin:
                return True
    return False


def _lane_path(a: Point, b: Point, lane: float, bend: float) -> list[Segment]:
    """a -> bend into the lane -> straight along it -> bend out into b."""
    x1, x2 = a[0] + bend, b[0] - bend
    k = bend * 0.55
    return [Segment(a, (a[0] + k, a[1]), (x1 - k, lane), (x1, lane)),
            Segment((x1, lane), (x1 + (x2 - x1) / 3, lane), (x2 - (x2 - x1) / 3, lane), (x2, lane)),
            Segment((x2, lane), (x2 + k, lane), (b[0] - k, b[1]), b)]


def route(a: Point, b: Point, obstacles: list[Rect]) -> list[Segment]:
    """The wire from output socket `a` to input socket `b` avoiding `obstacles` (the rects of every
    node except the two it joins): the S-curve when clear, else the free lane nearest the straight
    line. Backward wires and crowded places fall back to the S-curve."""
    direct = [curve(a, b)]
    near = [r for r in obstacles if r[2] > min(a[0], b[0]) - 60 and r[0] < max(a[0], b[0]) + 60]
    if not near or not _hits(direct[0].sample(32), near):
        return direct
    span = b[0] - a[0]
    if span < 80.0:
        return direct
    bend = min(40.0, span / 4)
    mid = (a[1] + b[1]) / 2
    lanes = {a[1], b[1]}
    for _x0, y0, _x1, y1 in near:
        lanes.add(y0 - LANE_MARGIN - 1)
        lanes.add(y1 + LANE_MARGIN + 1)
    for lane in sorted(lanes, key=lambda y: (abs(y - mid), y)):
        path = _lane_path(a, b, lane, bend)
        if not any(_hits(s.sample(16), near, LANE_MARGIN if i == 1 else 0.0) for i, s in enumerate(path)):
            return path
    return direct


def wire_hits(segments: list[Segment], rects: list[Rect]) -> bool:
    return any(_hits(s.sample(32), rects) for s in segments)


# ----------------------------------------------------------------------------------------- layout


def _layers(dg: nx.DiGraph) -> dict[str, int]:
    """Longest path from the sources, then every node moved as far right as its consumers allow
    (a mesh or probe source sits beside the node that uses it, not in column 0)."""
    layer: dict[str, int] = {}
    for i, gen in enumerate(nx.topological_generations(dg)):
        for n in gen:
            layer[n] = i
    for n in reversed(list(nx.topological_sort(dg))):
        succ = [layer[s] for s in dg.successors(n)]
        if succ:
            layer[n] = max(layer[n], min(succ) - 1)
    return layer


def _crossings(order: list[list[str]], down: dict[str, list[tuple[str, int]]], rank: dict[str, float]) -> int:
    total = 0
    for layer in order[1:]:
        pairs = sorted((rank[u], rank[v] + sub * 1e-3) for v in layer for u, sub in down.get(v, []))
        for i in range(len(pairs)):
            for j in range(i + 1, len(pairs)):
                if pairs[i][0] != pairs[j][0] and pairs[j][1] < pairs[i][1]:
                    total += 1
    return total


def auto_layout(graph: Graph, ids: list[str] | None = None) -> dict[str, Point]:
    """New top-left positions for `ids` (all nodes by default), left to right by data flow.

    The graph is not changed (the caller applies the positions through an undoable move). A partial
    layout keeps the selection's top-left corner where it was."""
    sel = list(graph.nodes) if ids is None else [i for i in ids if i in graph.nodes]
    if not sel:
        return {}
    chosen = set(sel)
    dg = graph.digraph(sel)
    edges = [e for e in graph.edges if e.src in chosen and e.dst in chosen]
    if not nx.is_directed_acyclic_graph(dg):
        return {}
    layer = _layers(dg)
    height = {n: node_height(graph.nodes[n].cls) for n in sel}
    # dummy chains for edges that skip layers; `up`/`down` lists hold (neighbour, port index)
    nlayers = max(layer.values()) + 1
    order: list[list[str]] = [[] for _ in range(nlayers)]
    up: dict[str, list[tuple[str, int]]] = {}
    down: dict[str, list[tuple[str, int]]] = {}
    port_y: dict[tuple[str, str, bool], float] = {}
    for n in sel:
        cls = graph.nodes[n].cls
        for i, p in enumerate(cls.inputs):
            port_y[(n, p.name, False)] = port_offset(i)
        for i, p in enumerate(cls.outputs):
            port_y[(n, p.name, True)] = port_offset(i)
    offs: dict[tuple[str, str], tuple[float, float]] = {}  # (u, v) link -> (y on u, y on v)
    for k, e in enumerate(edges):
        chain = [e.src] + [f"\0{k}.{i}" for i in range(layer[e.src] + 1, layer[e.dst])] + [e.dst]
        for i, d in enumerate(chain[1:-1], start=layer[e.src] + 1):
            layer[d] = i
            height[d] = DUMMY_H
        for u, v in zip(chain, chain[1:], strict=False):
            sub_u = port_y.get((e.src, e.src_port, True), 0.0) if u == e.src else DUMMY_H / 2
            sub_v = port_y.get((e.dst, e.dst_port, False), 0.0) if v == e.dst else DUMMY_H / 2
            down.setdefault(v, []).append((u, int(sub_u)))
            up.setdefault(u, []).append((v, int(sub_v)))
            offs[(u, v)] = (sub_u, sub_v)
    for n in list(layer):
        order[layer[n]].append(n)
    # initial order: graph file order (what the author wrote), dummies by their source's place
    file_rank = {n: i for i, n in enumerate(graph.nodes)}
    for lay in order:
        lay.sort(key=lambda n: file_rank.get(n, 1e9))
    rank = {n: float(i) for lay in order for i, n in enumerate(lay)}
    best = ([list(lay) for lay in order], _crossings(order, down, rank))
    for sweep in range(SWEEPS):
        rng = range(1, nlayers) if sweep % 2 == 0 else range(nlayers - 2, -1, -1)
        nbrs = down if sweep % 2 == 0 else up
        for li in rng:
            def bary(n: str, nbrs: dict = nbrs) -> float:
                ns = nbrs.get(n, [])
                return sum(rank[m] + s * 1e-3 for m, s in ns) / len(ns) if ns else rank[n]

            order[li].sort(key=lambda n: (bary(n), rank[n]))
            for i, n in enumerate(order[li]):
                rank[n] = float(i)
        c = _crossings(order, down, rank)
        if c < best[1]:
            best = ([list(lay) for lay in order], c)
        if c == 0:
            break
    order = best[0]
    # y placement: each layer stacked in order, pulled toward its neighbours' ports
    top: dict[str, float] = {}
    for lay in order:
        y = 0.0
        for n in lay:
            top[n] = y
            y += height[n] + NODE_GAP
    for sweep in range(12):
        seq = range(nlayers) if sweep % 2 == 0 else range(nlayers - 1, -1, -1)
        for li in seq:
            want = []
            for n in order[li]:
                ys = [top[m] + offs[(m, n)][0] - offs[(m, n)][1] for m, _s in down.get(n, [])]
                ys += [top[m] + offs[(n, m)][1] - offs[(n, m)][0] for m, _s in up.get(n, [])]
                want.append(sum(ys) / len(ys) if ys else top[n])
            for n, y in zip(order[li], _pack([height[n] for n in order[li]], want), strict=True):
                top[n] = y
    real = [n for n in sel]
    y_min = min(top[n] for n in real)
    out = {n: (layer[n] * LAYER_DX, round(top[n] - y_min, 1)) for n in real}
    x_min = min(x for x, _y in out.values())
    out = {n: (x - x_min, y) for n, (x, y) in out.items()}
    if ids is not None:  # a partial layout stays where the selection was
        x0 = min(_pos(graph, i)[0] for i in out)
        y0 = min(_pos(graph, i)[1] for i in out)
        out = {k: (x + x0, y + y0) for k, (x, y) in out.items()}
    return out


def _pack(heights: list[float], want: list[float]) -> list[float]:
    """Tops as near `want` (least squares) as keeping this order without overlaps allows
    (pool-adjacent-violators on blocks of touching nodes)."""
    blocks: list[list] = []  # [first index, last index, start, total length, sum of wanted starts, count]
    offsets = []
    for i, (h, w) in enumerate(zip(heights, want, strict=True)):
        offsets.append(0.0)
        blocks.append([i, i, w, h, w, 1])
        while len(blocks) > 1 and blocks[-2][2] + blocks[-2][3] + NODE_GAP > blocks[-1][2]:
            b = blocks.pop()
            a = blocks[-1]
            shift = a[3] + NODE_GAP
            for j in range(b[0], b[1] + 1):
                offsets[j] += shift
            a[1] = b[1]
            a[3] = a[3] + NODE_GAP + b[3]
            a[4] = a[4] + b[4] - shift * b[5]
            a[5] += b[5]
            a[2] = a[4] / a[5]
    tops = [0.0] * len(heights)
    for first, last, start, *_rest in blocks:
        for j in range(first, last + 1):
            tops[j] = start + offsets[j]
    return tops


def _pos(graph: Graph, nid: str) -> Point:
    p = graph.nodes[nid].ui.get("pos", [0.0, 0.0])
    try:
        return float(p[0]), float(p[1])
    except (TypeError, ValueError, IndexError):
        return 0.0, 0.0


# ----------------------------------------------------------------------------------------- measures


def positions(graph: Graph) -> dict[str, Point]:
    return {n: _pos(graph, n) for n in graph.nodes}


def overlaps(graph: Graph, pos: dict[str, Point] | None = None, gap: float = 0.0) -> list[tuple[str, str]]:
    """Pairs of node boxes (thumbnail room included) that overlap."""
    pos = pos or positions(graph)
    rects = {n: node_rect(pos[n], node_height(graph.nodes[n].cls)) for n in graph.nodes}
    ids = list(rects)
    out = []
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            ra, rb = rects[a], rects[b]
            if ra[0] < rb[2] + gap and rb[0] < ra[2] + gap and ra[1] < rb[3] + gap and rb[1] < ra[3] + gap:
                out.append((a, b))
    return out


def wires_under_nodes(graph: Graph, pos: dict[str, Point] | None = None) -> list[tuple[str, str]]:
    """(edge, node) for every routed wire that passes under a node it does not join."""
    pos = pos or positions(graph)
    rects = {n: node_rect(pos[n], node_height(graph.nodes[n].cls)) for n in graph.nodes}
    out = []
    for e in graph.edges:
        others = {n: r for n, r in rects.items() if n not in (e.src, e.dst)}
        a = port_point(graph, pos, e.src, e.src_port, True)
        b = port_point(graph, pos, e.dst, e.dst_port, False)
        segs = route(a, b, list(others.values()))
        for n, r in others.items():
            if wire_hits(segs, [r]):
                out.append((str(e), n))
    return out


def route_length(segments: list[Segment]) -> float:
    total = 0.0
    for s in segments:
        pts = s.sample(16)
        total += sum(math.dist(p, q) for p, q in zip(pts, pts[1:], strict=False))
    return total
