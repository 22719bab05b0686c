"""Mirror-ball layout (both directions) and CrossToCube's environment rotation."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import cubemap as cm
from nodeibl.algo import layouts as L
from nodeibl.datatypes import Cube, Image
from nodeibl.io.images import read_image
from nodeibl.testing import run_node
from tests.conftest import PROBES


@pytest.fixture(scope="module")
def probe() -> np.ndarray:
    # pisa, not grace: grace's sub-pixel windows make any two bilinear resamplings differ by tens of %
    return read_image(PROBES / "pisa.hdr", 1 << 30)[0][:, :, :3]


def _rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.sqrt(np.mean(b ** 2)))


# ----------------------------------------------------------------------------------- mirror ball


def test_mirror_ball_mapping_and_inverse():
    d, inside = L.mirror_ball_directions(64)
    assert np.allclose(np.linalg.norm(d, axis=-1), 1.0)
    u, v = L.direction_to_mirror_ball_uv(d[inside])
    c = (np.arange(64) + 0.5) / 32 - 1
    vv, uu = np.meshgrid(-c, c, indexing="ij")
    assert np.allclose(u, uu[inside], atol=1e-9) and np.allclose(v, vv[inside], atol=1e-9)
    # r = sin(theta / 2): the centre is -Z, r = sin(45 deg) is 90 deg away (on the horizon ring), +X right
    assert np.allclose(L.direction_to_mirror_ball_uv(np.array([[0.0, 0, -1], [1, 0, 0], [0, 1, 0]])),
                       [[0, np.sqrt(0.5), 0], [0, 0, np.sqrt(0.5)]], atol=1e-12)


def test_mirror_ball_solid_angles_cover_the_sphere():
    w = L.disc_solid_angles("mirror_ball", 512)
    assert w.sum() == pytest.approx(4 * np.pi, rel=2e-3)  # pixel-counted disc area, 4 per unit area


def test_mirror_ball_round_trip_goal(probe):
    """Issue goal: mirror ball -> cube -> lat-long within 5 % of lat-long -> cube -> lat-long within
    120 degrees of the ball's centre (-Z)."""
    ref = L.cube_to_image(L.image_to_cube(probe, "latlong", 64, "auto")[0], "latlong", 256)
    dirs = cm.latlong_directions(256, 128)
    near = dirs[..., 2] < -np.cos(np.radians(120))  # angle from -Z below 120 degrees
    err = {}
    for layout in L.DISCS:
        d, inside = L.disc_directions(layout, 256)
        disc = cm.sample_latlong(probe, d.astype(np.float32))  # a photograph of the probe's scene
        disc[~inside] = 0
        got = L.cube_to_image(L.image_to_cube(disc, layout, 64, "auto")[0], "latlong", 256)
        err[layout] = _rel_rms(got[near], ref[near])
    assert err["mirror_ball"] < 0.05
    assert err["angular"] < 0.05  # the angular layout keeps its accuracy (same code path as before)


def test_cube_to_mirror_ball_and_back(probe):
    cube, _ = L.image_to_cube(probe, "latlong", 64, "bilinear")
    out, ctx = run_node("CubeToImage", {"cube": Cube(cube)}, layout="mirror_ball", width=256)
    img = out["image"].pixels
    assert img.shape == (256, 256, 3) and ctx.stats["layout"] == "mirror_ball"
    d, inside = L.mirror_ball_directions(256)
    assert np.all(img[~inside] == 0)
    assert np.allclose(img[128, 128], cm.sample_cube(cube, d[128:129, 128].astype(np.float32))[0], rtol=1e-5)
    back, _ = run_node("CrossToCube", {"image": Image(img)}, layout="mirror_ball", size=64)
    dirs = cm.face_directions(64)
    front = dirs[..., 2] < -0.5  # the well-sampled half around -Z
    assert _rel_rms(back["cube"].faces[front], cube[front]) < 0.05


def test_square_images_still_read_as_angular():
    assert L.detect_layout(64, 64) == "angular"


# -------------------------------------------------------------------------------------- rotation


def test_rotation_matrix_conventions():
    fwd = np.array([0.0, 0, -1])
    assert np.array_equal(L.rotation_matrix(90, 0, 0) @ fwd, [-1, 0, 0])  # CCW seen from above
    assert np.array_equal(L.rotation_matrix(0, 90, 0) @ fwd, [0, 1, 0])  # pitch about +X tilts -Z up
    assert np.array_equal(L.rotation_matrix(0, 0, 90) @ np.array([1.0, 0, 0]), [0, -1, 0])  # roll about -Z
    r = L.rotation_matrix(30, 20, 10)
    order = L.rotation_matrix(0, 0, 10) @ L.rotation_matrix(0, 20, 0) @ L.rotation_matrix(30, 0, 0)
    assert np.allclose(r, order) and np.allclose(r @ r.T, np.eye(3))


def test_a_source_direction_appears_at_r_d():
    """A smooth environment f: the rotated cube at direction d holds f(R^T d)."""
    dirs = cm.latlong_directions(512, 256)
    a = np.array([0.3, -0.5, 0.8])
    ll = (1.5 + dirs @ a + 0.5 * dirs[..., 0] * dirs[..., 1])[..., None].astype(np.float32)
    r = L.rotation_matrix(40, -25, 15)
    faces, _ = L.image_to_cube(ll, "latlong", 32, "bilinear", r)
    src = cm.face_directions(32) @ r  # rows: R^T d
    want = 1.5 + src @ a + 0.5 * src[..., 0] * src[..., 1]
    assert np.abs(faces[..., 0] - want).max() < 2e-3


@pytest.mark.parametrize("filter", ["bilinear", "area"])
def test_yaw_90_is_a_quarter_turn_of_the_latlong(probe, filter):
    size = 32 if filter == "area" else 64
    rolled = np.roll(probe, -probe.shape[1] // 4, axis=1)  # -Z (u = 0.5) moves to -X (u = 0.25)
    out, ctx = run_node("CrossToCube", {"image": Image(probe)}, layout="latlong", size=size, filter=filter,
                        rotation=[90, 0, 0])
    ref, _ = run_node("CrossToCube", {"image": Image(rolled)}, layout="latlong", size=size, filter=filter)
    assert ctx.stats["rotation"] == [90.0, 0.0, 0.0]
    assert _rel_rms(out["cube"].faces, ref["cube"].faces) < 0.01


@pytest.mark.parametrize("rot", [[90, 0, 0], [0, 90, 0], [0, 0, 180], [90, 90, -90], [180, 0, 0]])
def test_right_angles_permute_cube_faces_exactly(rot):
    rng = np.random.default_rng(1)
    cross = L.cube_to_cells(rng.random((6, 16, 16, 3), np.float32), "vertical_cross")
    base, _ = run_node("CrossToCube", {"image": Image(cross)}, layout="vertical_cross")
    out, _ = run_node("CrossToCube", {"image": Image(cross)}, layout="vertical_cross", rotation=rot)
    f0, f1 = base["cube"].faces, out["cube"].faces
    r = L.rotation_matrix(*rot)
    assert np.array_equal(f1, cm.sample_cube(f0, (cm.face_directions(16) @ r).astype(np.float32), "nearest"))
    assert np.array_equal(np.sort(f1, axis=None), np.sort(f0, axis=None))  # a permutation of the texels


def test_rotation_keeps_energy_with_area_filter(probe):
    r = L.rotation_matrix(33, 12, -7)
    a, info = L.image_to_cube(probe, "latlong", 16, "area", r)
    b, _ = L.image_to_cube(probe, "latlong", 16, "area")
    w = cm.texel_solid_angles(16)[..., None]
    assert info["filter"] == "area"
    assert (a * w).sum() == pytest.approx((b * w).sum(), rel=0.01)
