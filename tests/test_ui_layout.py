"""The layered auto-layout and wire routing (no display needed): every example graph lays out with
no overlapping nodes and no wire drawn under a node it does not join, and the stored example
positions are that layout."""

from __future__ import annotations

import json
import os
from pathlib import Path

os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")

import pytest  # noqa: E402

from nodeibl.graph import Graph  # noqa: E402
from nodeibl.ui import layout  # noqa: E402

GRAPHS = sorted((Path(__file__).resolve().parents[1] / "graphs").glob("*.json"))


@pytest.mark.parametrize("path", GRAPHS, ids=lambda p: p.stem)
def test_example_graph_auto_layout_has_no_overlaps_and_no_wires_under_nodes(path):
    g = Graph.load(path)
    pos = layout.auto_layout(g)
    assert set(pos) == set(g.nodes)
    assert layout.overlaps(g, pos) == []
    assert layout.wires_under_nodes(g, pos) == []
    # the file's own positions are the auto-layout (re-laid out with it), so they pass too
    assert layout.overlaps(g) == [] and layout.wires_under_nodes(g) == []


def test_example_graphs_only_changed_ui_positions():
    for path in GRAPHS:
        doc = json.loads(path.read_text(encoding="utf-8"))
        for nd in doc["nodes"]:
            assert set(nd["ui"]) == {"pos"}


def test_the_measures_catch_overlaps_and_wires_through_nodes(tmp_path):
    g = Graph(tmp_path)
    g.add_node("Constant", "a", {}, {"pos": [0, 0]})
    g.add_node("SCurve", "b", {}, {"pos": [600, 0]})
    g.add_node("SCurve", "mid", {}, {"pos": [300, -20]})  # sits on the straight wire a -> b
    g.add_node("SCurve", "over", {}, {"pos": [650, 40]})  # overlaps b
    g.connect("a", "image", "b", "image")
    assert layout.overlaps(g) == [("b", "over")]
    a = layout.port_point(g, layout.positions(g), "a", "image", True)
    b = layout.port_point(g, layout.positions(g), "b", "image", False)
    mid = layout.node_rect((300, -20), layout.node_height(g.nodes["mid"].cls))
    assert layout.wire_hits([layout.curve(a, b)], [mid])  # the plain S-curve goes through mid
    routed = layout.route(a, b, [mid])
    assert len(routed) == 3 and not layout.wire_hits(routed, [mid])  # the routed wire goes around
    assert layout.wires_under_nodes(g) == [] or all(n != "mid" for _e, n in layout.wires_under_nodes(g))


def test_sources_sit_next_to_their_consumer(tmp_path):
    g = Graph(tmp_path)
    for nid in ("c1", "c2"):
        g.add_node("Constant", nid, {}, {})
    g.add_node("SCurve", "t1", {}, {})
    g.add_node("SCurve", "t2", {}, {})
    g.add_node("ContactSheet", "sheet", {}, {})
    g.connect("c2", "image", "t1", "image")
    g.connect("t1", "image", "t2", "image")
    g.connect("c1", "image", "sheet", "images")
    g.connect("t2", "image", "sheet", "images")
    pos = layout.auto_layout(g)
    assert pos["sheet"][0] == 3 * layout.LAYER_DX
    assert pos["c2"][0] == 0.0 and pos["c1"][0] == 2 * layout.LAYER_DX  # not in column 0
    assert layout.overlaps(g, pos) == [] and layout.wires_under_nodes(g, pos) == []


def test_barycenter_sweeps_remove_crossings(tmp_path):
    g = Graph(tmp_path)
    for nid in ("c1", "c2"):
        g.add_node("Constant", nid, {}, {})
    for nid in ("t1", "t2"):
        g.add_node("SCurve", nid, {}, {})
    g.add_node("ContactSheet", "sheet", {}, {})
    g.connect("c1", "image", "t2", "image")  # written crossed
    g.connect("c2", "image", "t1", "image")
    g.connect("t1", "image", "sheet", "images")
    g.connect("t2", "image", "sheet", "images")
    pos = layout.auto_layout(g)
    # the two wires do not cross: c1 is above c2 exactly when t2 (its consumer) is above t1
    assert (pos["c1"][1] < pos["c2"][1]) == (pos["t2"][1] < pos["t1"][1])
    assert pos["c1"][1] != pos["c2"][1]


def test_pack_keeps_order_and_gaps_and_stays_near_wishes():
    tops = layout._pack([100, 100, 100], [0, 10, 500])
    assert tops[1] - tops[0] == pytest.approx(100 + layout.NODE_GAP)
    assert tops[0] == pytest.approx(5 - (100 + layout.NODE_GAP) / 2)  # the pair centres on its wishes
    assert tops[2] == 500


def test_headers_elide_long_ids_and_type_names(qapp):
    from PySide6.QtGui import QFontMetricsF

    from nodeibl.ui.items import NODE_W, elided_header, header_fonts

    title, kind = elided_header("a_really_long_node_identifier_from_a_script", "RenderToFBO")
    tf, kf = header_fonts()
    used = QFontMetricsF(tf).horizontalAdvance(title) + QFontMetricsF(kf).horizontalAdvance(kind)
    assert title.endswith("…") and used <= NODE_W - 22
    assert elided_header("load", "HDRLoad") == ("load", "HDRLoad")  # short: untouched


def test_framing_keeps_text_readable_and_shows_a_minimap(qtbot, tmp_path, monkeypatch):
    from nodeibl.ui.mainwindow import MainWindow
    from nodeibl.ui.view import READABLE_ZOOM

    monkeypatch.setenv("NODEIBL_APP_DIR", str(tmp_path / "app"))
    w = MainWindow(interactive=False, use_gl=False)
    qtbot.addWidget(w)
    w.resize(1400, 900)
    w.show()
    try:
        w.open_path(GRAPHS[0].parent / "fig22_four_probes.json", offer_recovery=False)
        w.view.frame(False)
        assert w.view.zoom() >= READABLE_ZOOM - 1e-6  # 29 nodes do not fit at 8 px text: no smaller
        assert w.view.minimap.isVisible()
        w.open_path(GRAPHS[0].parent / "median_cut.json", offer_recovery=False)
        w.view.frame(False)
        assert w.view.zoom() >= READABLE_ZOOM and not w.view.minimap.isVisible()  # two nodes fit
    finally:
        w.evaluator.shutdown(5.0)
