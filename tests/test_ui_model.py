"""Editor logic without a display: layout, clipboard, paste remapping, search, drops, recent files,
autosave/recovery, the display transform and the viewport shader against its numpy reference."""

from __future__ import annotations

import json
import math
import os
import time

import numpy as np
import pytest

from nodeibl.datatypes import Cube, Image, Mesh
from nodeibl.graph import Graph
from nodeibl.ui import model, preview
from tests._ui import render_rgb8


def chain_graph(tmp_path) -> Graph:
    g = Graph(tmp_path)
    g.add_node("Constant", "c", {"intensity": 2.0})
    g.add_node("Save", "s1", {"path": "a.png"})
    g.add_node("Save", "s2", {"path": "b.png"})
    g.add_node("Save", "s3", {"path": "c.png"})
    g.connect("c", "image", "s1", "image")
    g.connect("s1", "image", "s2", "image")
    g.connect("c", "image", "s3", "image")
    return g


def test_auto_layout_columns_follow_topological_generations(tmp_path):
    g = chain_graph(tmp_path)
    pos = model.auto_layout(g)
    assert pos["c"][0] == 0.0
    assert pos["s1"][0] == pos["s3"][0] == model.LAYOUT_DX
    assert pos["s2"][0] == 2 * model.LAYOUT_DX
    assert pos["s1"][1] != pos["s3"][1]  # same column, different rows
    assert g.nodes["c"].ui == {}  # pure: the graph is untouched
    assert model.needs_layout(g)
    g.nodes["c"].ui["pos"] = [1, 2]
    assert not model.needs_layout(g)


def test_auto_layout_of_a_selection_stays_where_it_was(tmp_path):
    g = chain_graph(tmp_path)
    for i, nid in enumerate(g.nodes):
        g.nodes[nid].ui["pos"] = [1000.0 + i * 7, 500.0 - i * 3]
    pos = model.auto_layout(g, ["s1", "s2"])
    assert set(pos) == {"s1", "s2"}
    assert pos["s1"] == (1007.0, 494.0)  # min x / min y of the selection
    assert pos["s2"][0] - pos["s1"][0] == model.LAYOUT_DX


def test_clipboard_roundtrip_and_paste_remaps_ids_and_edges(tmp_path):
    g = chain_graph(tmp_path)
    g.nodes["c"].ui["pos"] = [10.0, 20.0]
    text = model.clipboard_text(g, ["c", "s1"])
    doc = model.parse_clipboard(text)
    assert doc is not None and {n["id"] for n in doc["nodes"]} == {"c", "s1"}
    assert doc["edges"] == [{"from": "c.image", "to": "s1.image"}]  # s2/s3 edges leave the selection
    nodes, edges = model.remap_for_paste(g, doc)
    new_ids = [n["id"] for n in nodes]
    assert new_ids == ["c1", "s4"]  # first unused numbers, never an existing id
    assert edges == [("c1", "image", "s4", "image")]
    assert nodes[0]["params"] == {"intensity": 2.0}
    assert nodes[0]["ui"]["pos"] == [10.0 + model.PASTE_OFFSET, 20.0 + model.PASTE_OFFSET]
    # pasting into a graph that lacks the ids keeps them
    other = Graph(tmp_path)
    nodes2, _ = model.remap_for_paste(other, doc)
    assert [n["id"] for n in nodes2] == ["c", "s1"]


@pytest.mark.parametrize("text", ["", "hello", "[1, 2]", json.dumps({"format": "other", "nodes": []})])
def test_parse_clipboard_rejects_non_graphs(text):
    assert model.parse_clipboard(text) is None


def test_paste_drops_unknown_types_and_dangling_edges(tmp_path):
    doc = {"format": "nodeibl-graph", "version": 1,
           "nodes": [{"id": "a", "type": "NoSuchType"}, {"id": "b", "type": "Constant"}],
           "edges": [{"from": "a.image", "to": "b.image"}, {"from": "bad"}]}
    nodes, edges = model.remap_for_paste(Graph(tmp_path), doc)
    assert [n["id"] for n in nodes] == ["b"] and edges == []


def test_search_types_ranks_prefix_before_substring():
    assert model.search_types("const")[0] == "Constant"
    assert model.search_types("save") == ["Save"]
    assert "HDRLoad" in model.search_types("input")  # category match
    assert model.search_types("zzzz-no-match") == []
    everything = model.search_types("")
    assert {"Constant", "HDRLoad", "Save"} <= set(everything)


def test_node_for_file_rules(tmp_path):
    (tmp_path / "probes").mkdir()
    probe = tmp_path / "probes" / "x.hdr"
    assert model.node_for_file(probe, tmp_path) == ("HDRLoad", {"path": "probes/x.hdr"})
    assert model.node_for_file(tmp_path / "y.EXR", tmp_path) == ("HDRLoad", {"path": "y.EXR"})
    outside = tmp_path.parent / "z.hdr"
    assert model.node_for_file(outside, tmp_path) == ("HDRLoad", {"path": str(outside.resolve())})
    assert model.node_for_file(tmp_path / "notes.txt", tmp_path) is None
    from nodeibl import registry

    obj = model.node_for_file(tmp_path / "bunny.obj", tmp_path)
    if registry.get("Mesh") is None:
        assert obj is None  # no mesh node installed: nothing to create
    else:
        assert obj == ("Mesh", {"shape": "obj", "path": "bunny.obj"})


def test_recent_files_most_recent_first_deduplicated_and_bounded(tmp_path):
    store = tmp_path / "app" / "recent.json"
    r = model.RecentFiles(store, limit=3)
    assert r.load() == []
    for name in ["a", "b", "c", "a", "d"]:
        r.add(tmp_path / f"{name}.json")
    assert r.load() == [str(tmp_path / f"{n}.json") for n in ["d", "a", "c"]]
    assert r.remove(str(tmp_path / "a.json")) == [str(tmp_path / "d.json"), str(tmp_path / "c.json")]
    store.write_text("{corrupt")
    assert r.load() == []


def test_autosave_paths_and_recovery(tmp_path):
    app_dir = tmp_path / "app"
    graph_file = tmp_path / "scene.json"
    auto = model.autosave_path(graph_file, app_dir)
    assert auto.parent == app_dir / "autosave" and auto.name.startswith("scene-")  # not in the project
    assert model.autosave_path(tmp_path / "sub" / "scene.json", app_dir) != auto  # same name elsewhere
    assert model.autosave_path(None, app_dir) == app_dir / "untitled.autosave.json"
    g = chain_graph(tmp_path)
    g.save(graph_file)
    assert model.recovery_for(graph_file, app_dir) is None
    g.set_param("c", "intensity", 5.0)  # an unsaved edit, then a "crash"
    auto = model.autosave_path(graph_file, app_dir)
    model.write_autosave(g, auto)
    os.utime(graph_file, (time.time() - 60, time.time() - 60))
    assert model.recovery_for(graph_file, app_dir) == auto
    back = model.load_autosave(auto)
    assert back.to_json() == g.to_json()
    assert back.path == graph_file.resolve() and back.base_dir == g.base_dir
    # saving the graph after the autosave makes the autosave stale
    g.save(graph_file)
    os.utime(auto, (time.time() - 60, time.time() - 60))
    assert model.recovery_for(graph_file, app_dir) is None


def test_to_srgb8_matches_the_srgb_formula():
    x = np.array([[[0.0, 0.002, 0.0031308], [0.18, 0.5, 1.0], [2.0, -1.0, np.nan]]], np.float32)
    out = preview.to_srgb8(x)
    def curve(v: float) -> int:
        return round((1.055 * v ** (1 / 2.4) - 0.055) * 255)

    expect = [0, round(0.002 * 12.92 * 255), round(0.0031308 * 12.92 * 255), curve(0.18), curve(0.5), 255, 255, 0, 0]
    assert out.reshape(-1).tolist() == expect
    # one stop of exposure doubles the linear value
    assert preview.to_srgb8(np.full((1, 1, 3), 0.25, np.float32), 1.0).tolist() == \
        preview.to_srgb8(np.full((1, 1, 3), 0.5, np.float32)).tolist()


def test_thumbnail_shapes_and_auto_exposure():
    img = Image(np.linspace(0, 100, 512 * 256 * 3, dtype=np.float32).reshape(256, 512, 3))
    t = preview.thumbnail(img)
    assert t.dtype == np.uint8 and t.shape == (56, 112, 3)
    tiny = preview.thumbnail(Image(np.full((4, 8, 3), 1000.0, np.float32)))
    assert tiny.shape == (4, 8, 3)
    assert abs(int(tiny[0, 0, 0]) - int(preview.to_srgb8(np.float32([0.8]))[0])) <= 1  # p90 -> 0.8
    cube = Cube(np.ones((6, 16, 16, 3), np.float32))
    tc = preview.thumbnail(cube)
    assert tc.shape[2] == 3 and tc.shape[1] == 2 * tc.shape[0]
    mesh = Mesh(np.zeros((3, 3)), np.zeros((3, 3)), np.zeros((3, 2)), np.array([[0, 1, 2]]))
    assert preview.thumbnail(mesh) is None
    assert preview.summary(mesh) == "mesh: 3 vertices, 1 triangles"
    assert preview.summary(img) == "image 512x256x3"
    assert preview.pixel_under(img, 511.5, 0.2) == tuple(float(v) for v in img.pixels[0, 511])
    assert preview.pixel_under(img, -1, 0) is None


# ------------------------------------------------------------------------------- viewport shader vs numpy


def test_display_shader_image_matches_numpy(gl):
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    r = DisplayRenderer(gl)
    rng = np.random.default_rng(1)
    img = (rng.random((24, 40, 3)) * 3).astype(np.float32)
    r.set_image(img)
    out = render_rgb8(gl, lambda: r.draw((40, 24), ViewParams(exposure=-0.7)), 40, 24)
    assert np.abs(out - preview.to_srgb8(img, -0.7)).max() <= 1
    # zoom 2x with an offset: framebuffer pixel (x, y) shows image pixel ((x - 6) / 2, (y - 4) / 2)
    out = render_rgb8(gl, lambda: r.draw((40, 24), ViewParams(scale=4.0, offset=(6.0, 4.0))), 40, 24)
    ref = preview.to_srgb8(img)
    assert np.abs(out[4 + 4 * 3 + 1, 6 + 4 * 5 + 2] - ref[3, 5]).max() <= 1
    assert out[0, 0].tolist() == out[1, 1].tolist()  # outside the image: the checker background
    r.release()


def _smooth_cube(n: int) -> np.ndarray:
    from nodeibl.algo.cubemap import face_directions

    d = face_directions(n)
    return np.stack([0.5 + 0.4 * d[..., 0], 0.5 + 0.4 * d[..., 1], 0.5 + 0.4 * d[..., 2]], -1).astype(np.float32)


def test_display_shader_cube_latlong_and_skybox_match_numpy(gl):
    from nodeibl.algo.camera import OrbitCamera
    from nodeibl.algo.cubemap import latlong_directions, sample_cube
    from nodeibl.ui.display_gl import DisplayRenderer, ViewParams

    faces = _smooth_cube(32)
    r = DisplayRenderer(gl)
    r.set_cube(faces, latlong=True)
    w, h = 64, 32
    out = render_rgb8(gl, lambda: r.draw((w, h), ViewParams()), w, h)
    dirs = latlong_directions(w, h)
    ref = preview.to_srgb8(0.5 + 0.4 * dirs)  # the cube holds a linear function of direction
    assert np.abs(out - ref).max() <= 3
    r.set_cube_mode(latlong=False)
    vp = ViewParams(look_yaw=30.0, look_pitch=-20.0, fov=70.0)
    out = render_rgb8(gl, lambda: r.draw((48, 32), vp), 48, 32)
    rays = OrbitCamera(yaw=30.0, pitch=-20.0, distance=1.0, fov=70.0).ray_directions(48, 32)
    ref = preview.to_srgb8(sample_cube(faces, rays))
    assert np.abs(out - ref).max() <= 3
    assert math.isclose(float(np.abs(out - ref).mean()), 0.0, abs_tol=0.6)
    r.release()


def test_display_referred_images_show_their_own_values():
    import numpy as np

    from nodeibl.datatypes import Image
    from nodeibl.ui import preview

    img = Image(np.full((2, 2, 3), 0.5, np.float32), {"encoding": "display"})
    assert preview.to_srgb8(preview.image_rgb(img))[0, 0, 0] == 128
    assert preview.thumbnail(img)[0, 0, 0] == 128
