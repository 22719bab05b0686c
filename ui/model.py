"""Editor logic that needs no Qt: auto-layout, clipboard documents, paste id remapping, Tab search,
file drop rules, recent files and autosave paths. Kept apart so tests can check it without a display.
"""

from __future__ import annotations

import copy
import hashlib
import json
import os
from pathlib import Path
from typing import Any

from nodeibl import registry
from nodeibl.graph import Graph

from . import layout

CLIPBOARD_MIME = "application/x-nodeibl-graph"
LAYOUT_DX = layout.LAYER_DX
PASTE_OFFSET = 40.0
RECENT_MAX = 10


# ----------------------------------------------------------------------------------------- layout


def auto_layout(graph: Graph, ids: list[str] | None = None) -> dict[str, tuple[float, float]]:
    """Layered auto-layout (see `layout.auto_layout`): new positions for `ids` (all by default)."""
    return layout.auto_layout(graph, ids)


def _pos(graph: Graph, nid: str) -> tuple[float, float]:
    p = graph.nodes[nid].ui.get("pos", [0.0, 0.0])
    try:
        return float(p[0]), float(p[1])
    except (TypeError, ValueError, IndexError):
        return 0.0, 0.0


def node_pos(graph: Graph, nid: str) -> tuple[float, float]:
    """A node's editor position (ui.pos), (0, 0) when absent or malformed."""
    return _pos(graph, nid)


def unconnected_inputs(graph: Graph, nid: str) -> list[str]:
    """Required single inputs of `nid` without a wire: the node waits for them (a neutral state)."""
    node = graph.nodes.get(nid)
    if node is None:
        return []
    wired = {e.dst_port for e in graph.edges if e.dst == nid}
    return [p.name for p in node.cls.inputs if not p.optional and not p.multi and p.name not in wired]


def waiting_for_input(graph: Graph, nid: str, report: Any) -> list[str]:
    """The missing inputs when `report` is the error of a node that is only waiting for a wire."""
    node = graph.nodes.get(nid)
    if report is None or report.status != "error" or node is None or node.mute:
        return []
    return unconnected_inputs(graph, nid)


def needs_layout(graph: Graph) -> bool:
    """True when no node has a position, e.g. a hand-written or generated graph."""
    return bool(graph.nodes) and not any("pos" in n.ui for n in graph.nodes.values())


# ----------------------------------------------------------------------------------------- clipboard


def clipboard_text(graph: Graph, ids: list[str]) -> str:
    """The selected nodes and the edges among them as a graph document (JSON text)."""
    return json.dumps(graph.subgraph_json(ids), indent=1)


def parse_clipboard(text: str) -> dict | None:
    """A graph document from clipboard text, or None when the text is not one."""
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, TypeError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != "nodeibl-graph" or not isinstance(doc.get("nodes"), list):
        return None
    return doc


def remap_for_paste(graph: Graph, doc: dict, offset: tuple[float, float] = (PASTE_OFFSET, PASTE_OFFSET)
                    ) -> tuple[list[dict], list[tuple[str, str, str, str]]]:
    """Give pasted nodes ids unused in `graph` and shift them by `offset`.

    Returns (node dicts with id/type/params/ui/mute, edges as (src, src_port, dst, dst_port)) with
    edges rewritten to the new ids; edges to nodes outside the document are dropped."""
    taken = set(graph.nodes)
    mapping: dict[str, str] = {}
    nodes: list[dict] = []
    for nd in doc.get("nodes", []):
        if not isinstance(nd, dict) or graph.registry.get(str(nd.get("type"))) is None:
            continue
        old = str(nd.get("id") or nd["type"].lower())
        new = _fresh_id(old, taken)
        taken.add(new)
        mapping[old] = new
        ui = copy.deepcopy(nd.get("ui") or {})
        x, y = ui.get("pos", [0.0, 0.0]) if isinstance(ui.get("pos"), list) else (0.0, 0.0)
        ui["pos"] = [float(x) + offset[0], float(y) + offset[1]]
        nodes.append({"id": new, "type": nd["type"], "params": copy.deepcopy(nd.get("params") or {}),
                      "ui": ui, "mute": nd.get("mute") is True})
    edges = []
    for ed in doc.get("edges", []):
        try:
            s, sp = str(ed["from"]).rsplit(".", 1)
            d, dp = str(ed["to"]).rsplit(".", 1)
        except (KeyError, ValueError, TypeError):
            continue
        if s in mapping and d in mapping:
            edges.append((mapping[s], sp, mapping[d], dp))
    return nodes, edges


def _fresh_id(old: str, taken: set[str]) -> str:
    """`old` itself when free, else the base name with the first unused number (load1, load2...)."""
    if old not in taken:
        return old
    base = old.rstrip("0123456789") or old
    i = 1
    while f"{base}{i}" in taken:
        i += 1
    return f"{base}{i}"


# ----------------------------------------------------------------------------------------- search


def search_types(query: str, catalogue: registry.Registry | None = None) -> list[str]:
    """Node types matching a Tab-search query: name prefix first, then substring of name/category/doc.
    `catalogue`: the document's node catalogue (default: the built-ins)."""
    q = query.strip().lower()
    cat = (catalogue or registry.BUILTINS).catalogue()
    if not q:
        return sorted(cat, key=lambda n: (cat[n].category, n))
    scored = []
    for name, cls in cat.items():
        low = name.lower()
        if low.startswith(q):
            score = 0
        elif q in low:
            score = 1
        elif q in cls.category.lower():
            score = 2
        elif q in cls.doc.lower():
            score = 3
        else:
            continue
        scored.append((score, name))
    return [n for _s, n in sorted(scored)]


# ----------------------------------------------------------------------------------------- drops

DROP_RULES: dict[str, tuple[str, dict[str, Any]]] = {
    ".hdr": ("HDRLoad", {}),
    ".exr": ("HDRLoad", {}),
    ".obj": ("Mesh", {"shape": "obj"}),
}


def node_for_file(path: str | Path, base_dir: Path | None = None) -> tuple[str, dict[str, Any]] | None:
    """(node type, params) for a file dropped on the editor, or None when nothing loads it."""
    p = Path(path)
    rule = DROP_RULES.get(p.suffix.lower())
    if rule is None or registry.get(rule[0]) is None:
        return None
    type_name, params = rule[0], dict(rule[1])
    cls = registry.get(type_name)
    params = {k: v for k, v in params.items() if cls.param(k) is not None}
    if cls.param("path") is None:
        return None
    params["path"] = relative_path(p, base_dir)
    return type_name, params


def relative_path(path: str | Path, base_dir: Path | None) -> str:
    """A path relative to the graph's folder when it lies below it (portable graphs), else absolute."""
    p = Path(path).resolve()
    if base_dir is not None:
        try:
            return p.relative_to(base_dir.resolve()).as_posix()
        except ValueError:
            pass
    return str(p)


# ----------------------------------------------------------------------------------------- files


class RecentFiles:
    """Most-recent-first list of graph files, persisted as JSON (missing/corrupt file = empty list)."""

    def __init__(self, store: str | Path, limit: int = RECENT_MAX) -> None:
        self.store = Path(store)
        self.limit = limit

    def load(self) -> list[str]:
        try:
            items = json.loads(self.store.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError):
            return []
        return [s for s in items if isinstance(s, str)][: self.limit] if isinstance(items, list) else []

    def add(self, path: str | Path) -> list[str]:
        p = str(Path(path).resolve())
        items = [p] + [s for s in self.load() if s != p]
        items = items[: self.limit]
        self._save(items)
        return items

    def remove(self, path: str) -> list[str]:
        items = [s for s in self.load() if s != path]
        self._save(items)
        return items

    def _save(self, items: list[str]) -> None:
        from nodeibl.io.atomic import atomic_write_text

        self.store.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.store, json.dumps(items, indent=1) + "\n")


def autosave_path(graph_path: str | Path | None, app_dir: str | Path) -> Path:
    """Where the recovery copy of a graph goes: always in the per-user app data folder (never in the
    user's project folder), `autosave/NAME-HASH.autosave.json` where HASH tells apart graphs of the
    same name in different folders; `untitled.autosave.json` for a graph never saved."""
    if graph_path:
        p = Path(graph_path).resolve()
        digest = hashlib.sha1(str(p).encode("utf-8")).hexdigest()[:12]
        return Path(app_dir) / "autosave" / f"{p.stem}-{digest}.autosave.json"
    return Path(app_dir) / "untitled.autosave.json"


def recovery_for(graph_path: str | Path | None, app_dir: str | Path) -> Path | None:
    """An autosave left by a session that did not close cleanly and is newer than the graph file."""
    auto = autosave_path(graph_path, app_dir)
    if not auto.is_file():
        return None
    if graph_path and Path(graph_path).is_file() and os.path.getmtime(graph_path) > os.path.getmtime(auto):
        return None
    return auto


def write_autosave(graph: Graph, target: Path) -> None:
    """Write the recovery copy atomically; paths stay relative to the graph's own folder."""
    from nodeibl.io.atomic import atomic_write_text

    doc = graph.to_json()
    doc["autosave_of"] = str(graph.path) if graph.path else None
    doc["autosave_base_dir"] = str(graph.base_dir)
    target.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(target, json.dumps(doc, indent=1) + "\n")


def load_autosave(target: Path, catalogue: registry.Registry | None = None) -> Graph:
    """Rebuild a graph from its recovery copy (same base folder and file path as before the crash)."""
    doc = json.loads(target.read_text(encoding="utf-8"))
    of = doc.pop("autosave_of", None)
    base = doc.pop("autosave_base_dir", None) or str(target.parent)
    g = Graph.from_json(doc, base, source=str(target), registry=catalogue)
    g.path = Path(of) if of else None
    return g
