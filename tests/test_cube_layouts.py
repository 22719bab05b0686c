"""Probe layouts (crosses, angular, strip, lat-long) and the CrossToCube / CubeToImage nodes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap as cm
from nodeibl.algo import layouts as L
from nodeibl.datatypes import Cube, Image
from nodeibl.testing import run_node

PROBES = Path(__file__).resolve().parents[1] / "graphs" / "probes"
LATLONG_PROBES = ("ennis", "grace", "pisa", "uffizi", "wells")
# measured ours (py360convert's e2c + c2e, from benchmarks/bench_cubemap.py): the bound is ours + ~5%
ROUND_TRIP_SMAPE = {"ennis": 0.096, "grace": 0.16, "pisa": 0.096, "uffizi": 0.107, "wells": 0.098}


def _read(name: str) -> np.ndarray:
    return oiio.ImageBuf(str(PROBES / f"{name}.hdr")).get_pixels(oiio.FLOAT)


def _lum(p: np.ndarray) -> np.ndarray:
    return 0.2125 * p[..., 0] + 0.7154 * p[..., 1] + 0.0721 * p[..., 2]


def _smape(a: np.ndarray, b: np.ndarray) -> float:
    la, lb = _lum(a), _lum(b)
    den = np.abs(la) + np.abs(lb)
    return float(np.mean(np.where(den > 0, 2 * np.abs(la - lb) / np.where(den > 0, den, 1), 0)))


def _smooth_faces(n: int) -> np.ndarray:
    d = cm.face_directions(n)
    v = 2 + np.sin(3 * d[..., 0]) + np.cos(2 * d[..., 1] + d[..., 2])
    return np.stack([v, v * 0.5, v * v * 0.1], axis=-1).astype(np.float32)


# ------------------------------------------------------------------------------------ orientation


def test_vertical_cross_faces_are_continuous_across_seams() -> None:
    n = 64
    ll = cm.latlong_directions(512, 256)
    img = (np.sin(3 * ll[..., 0]) + np.cos(2 * ll[..., 1] + ll[..., 2]) + 3)[..., None].astype(np.float32)
    cross = L.cube_to_cells(cm.latlong_to_cube(img, n), "vertical_cross")[..., 0]
    inner = np.abs(np.diff(cross[n:2 * n, n:2 * n], axis=0)).max()  # steepest step inside -Z
    seams = [cross[r - 1, n:2 * n] - cross[r, n:2 * n] for r in (n, 2 * n, 3 * n)]  # +Y|-Z|-Y|+Z
    seams += [cross[n:2 * n, c - 1] - cross[n:2 * n, c] for c in (n, 2 * n)]  # -X|-Z|+X
    for s in seams:
        assert np.abs(s).max() < 1.2 * inner
    # the check can fail: a face mirrored the wrong way breaks its seam
    bad = cross.copy()
    bad[3 * n:, n:2 * n] = bad[3 * n:, n:2 * n][:, ::-1]
    bad[3 * n:, n:2 * n] = bad[3 * n:, n:2 * n][::-1]  # upright +Z instead of rotated
    assert np.abs(bad[3 * n - 1, n:2 * n] - bad[3 * n, n:2 * n]).max() > 5 * inner


def test_cross_cells_show_the_documented_views() -> None:
    n = 8
    d, valid = L.layout_directions("vertical_cross", n)
    centre = lambda r, c: d[r * n + n // 2, c * n + n // 2]  # noqa: E731
    right = lambda r, c: d[r * n + n // 2, c * n + n - 1] - d[r * n + n // 2, c * n]  # noqa: E731
    assert np.allclose(np.round(centre(1, 1)), [0, 0, -1]) and right(1, 1)[0] > 0  # -Z, +X to the right
    assert np.allclose(np.round(centre(0, 1)), [0, 1, 0])  # +Y on top
    assert np.allclose(np.round(centre(1, 0)), [-1, 0, 0]) and np.allclose(np.round(centre(1, 2)), [1, 0, 0])
    assert np.allclose(np.round(centre(2, 1)), [0, -1, 0])
    assert np.allclose(np.round(centre(3, 1)), [0, 0, 1])
    assert valid.sum() == 6 * n * n and not valid[0, 0]
    # +Z at the bottom of the vertical cross is the horizontal cross's +Z rotated 180 degrees
    faces = np.random.default_rng(0).random((6, n, n, 1)).astype(np.float32)
    v = L.cube_to_cells(faces, "vertical_cross")
    h = L.cube_to_cells(faces, "horizontal_cross")
    assert np.array_equal(v[3 * n:, n:2 * n], h[n:2 * n, 3 * n:][::-1, ::-1])
    assert np.array_equal(v[n:2 * n], h[n:2 * n, :3 * n])  # same middle row -X, -Z, +X
    # the -Z cell is GL's -Z face mirrored left-right (GL's s runs toward -X on -Z)
    assert np.array_equal(v[n:2 * n, n:2 * n], faces[5][:, ::-1])
    # the strip is the raw GL faces side by side
    assert np.array_equal(L.cube_to_cells(faces, "strip"), np.concatenate(list(faces), axis=1))


@pytest.mark.parametrize("layout", ["vertical_cross", "horizontal_cross", "strip"])
def test_cell_layouts_round_trip_exactly(layout: str) -> None:
    faces = np.random.default_rng(1).random((6, 16, 16, 3)).astype(np.float32)
    img = L.cube_to_cells(faces, layout)
    assert np.array_equal(L.cells_to_cube(img, layout), faces)
    d, valid = L.layout_directions(layout, 16)
    assert np.array_equal(cm.sample_cube(faces, d[valid], "nearest"), img[valid])


def test_angular_map_geometry_and_round_trip() -> None:
    d, inside = L.angular_directions(64)
    assert d[32, 32, 2] < -0.99  # centre is -Z
    assert d[32, 63, 0] < 0.1 and d[32, 63, 2] > 0.99  # the rim is +Z
    assert d[32, 48, 0] > 0.99  # half way out to the right: 90 degrees from -Z, toward +X
    assert d[16, 32, 1] > 0.99  # half way up: +Y
    u, v = L.direction_to_angular_uv(d)
    c = (np.arange(64) + 0.5) / 32 - 1
    assert np.allclose(u[inside], np.broadcast_to(c[None, :], u.shape)[inside])
    assert L.angular_solid_angles(512).sum() == pytest.approx(4 * np.pi, rel=1e-3)
    faces = _smooth_faces(32)
    ang = L.cube_to_image(faces, "angular", 256)
    back, info = L.image_to_cube(ang, "angular", 32, "bilinear")
    fd = cm.face_directions(32)
    ok = fd[..., 2] < 0.9  # away from the rim singularity at +Z
    assert np.abs(back - faces)[ok].max() / faces[ok].max() < 0.01


@pytest.mark.parametrize("layout", ["latlong", "vertical_cross", "horizontal_cross", "angular"])
def test_every_layout_round_trips_through_the_nodes(layout: str) -> None:
    n = 32
    faces = _smooth_faces(n)
    width = {"latlong": 4 * n, "vertical_cross": 3 * n, "horizontal_cross": 4 * n, "angular": 8 * n}[layout]
    out, _ = run_node("CubeToImage", {"cube": Cube(faces)}, layout=layout, width=width)
    img = out["image"]
    back, ctx = run_node("CrossToCube", {"image": img}, layout="auto", size=n, filter="bilinear")
    assert ctx.stats["layout"] == layout
    got = back["cube"].faces
    if layout == "angular":
        ok = cm.face_directions(n)[..., 2] < 0.9
        err = np.abs(got - faces)[ok].max()
    else:
        err = np.abs(got - faces).max()
    tol = 0.0 if layout.endswith("cross") else 0.01 * faces.max()
    assert err <= tol


# ------------------------------------------------------------------------------- the real probes


@pytest.mark.parametrize("name", LATLONG_PROBES)
def test_probe_latlong_round_trip_smape(name: str) -> None:
    img = _read(name)
    h, w = img.shape[:2]
    faces = cm.latlong_to_cube(img, w // 4)
    back = cm.cube_to_latlong(faces, w)
    assert back.shape == img.shape
    s = _smape(img, back)
    assert s < ROUND_TRIP_SMAPE[name]
    # an area-filtered small cube keeps the probe's energy (sum of L dw) even with its tiny bright lights
    e_ll = np.sum(_lum(img) * cm.latlong_solid_angles(w, h))
    e_cube = np.sum(_lum(cm.latlong_to_cube(img, w // 16, "area")) * cm.texel_solid_angles(w // 16))
    assert e_cube == pytest.approx(e_ll, rel=0.025)  # texel coverage by pixel centres: 1-2% here


def test_angular_probe_converts_and_keeps_energy() -> None:
    ang = _read("grace_angular")
    out, ctx = run_node("CrossToCube", {"image": Image(ang)}, size=16)
    assert ctx.stats["layout"] == "angular" and ctx.stats["filter"] == "area"
    e_ang = np.sum(_lum(ang) * L.angular_solid_angles(ang.shape[1]))
    e_cube = np.sum(_lum(out["cube"].faces) * cm.texel_solid_angles(16))
    assert e_cube == pytest.approx(e_ang, rel=0.03)


# ------------------------------------------------------------------------------------------ nodes


@pytest.mark.parametrize(("shape", "layout"), [((128, 256), "latlong"), ((64, 48), "vertical_cross"),
                                               ((48, 64), "horizontal_cross"), ((50, 50), "angular"),
                                               ((16, 96), "strip")])
def test_auto_layout_detection(shape: tuple[int, int], layout: str) -> None:
    img = Image(np.ones((*shape, 3), np.float32))
    out, ctx = run_node("CrossToCube", {"image": img})
    assert ctx.stats["layout"] == layout
    assert any(layout in m for m in ctx.messages)
    assert out["cube"].size == L.native_face_size(layout, shape[1], shape[0])
    assert np.allclose(out["cube"].faces, 1.0, atol=1e-5)


def test_cross_to_cube_stats_and_minification() -> None:
    img = Image(_read("grace"))
    out, ctx = run_node("CrossToCube", {"image": img}, layout="latlong", size=8)
    assert ctx.stats["source"] == "256x128" and ctx.stats["face_size"] == 8
    assert ctx.stats["minified"] is True and ctx.stats["filter"] == "area"
    assert out["cube"].faces.shape == (6, 8, 8, 3)
    _, ctx = run_node("CrossToCube", {"image": img}, layout="latlong", size=128)
    assert ctx.stats["minified"] is False and ctx.stats["filter"] == "bilinear"


def test_bad_aspect_ratio_is_a_clear_error() -> None:
    img = Image(np.ones((100, 300, 3), np.float32))
    with pytest.raises(ValueError, match=r"vertical_cross.*300x100"):
        run_node("CrossToCube", {"image": img}, layout="vertical_cross")
    with pytest.raises(ValueError, match=r"300x100"):
        run_node("CrossToCube", {"image": img}, layout="auto")
    with pytest.raises(ValueError, match=r"width.*multiple of 3"):
        run_node("CubeToImage", {"cube": Cube(np.ones((6, 4, 4, 3), np.float32))},
                 layout="vertical_cross", width=13)


def test_cube_to_image_default_width_keeps_resolution() -> None:
    cube = Cube(_smooth_faces(16))
    out, ctx = run_node("CubeToImage", {"cube": cube})
    assert out["image"].pixels.shape == (32, 64, 3)
    assert ctx.stats["output"] == "64x32"
    out, _ = run_node("CubeToImage", {"cube": cube}, layout="horizontal_cross")
    assert out["image"].pixels.shape == (48, 64, 3)
