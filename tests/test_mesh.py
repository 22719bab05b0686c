"""Mesh generators, Newell's teapot, the OBJ reader, transforms and the Mesh node: numbers, not smoke."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import mesh as M
from nodeibl.algo import primitives as P
from nodeibl.algo import teapot as T
from nodeibl.algo.obj import ear_clip, load_obj
from nodeibl.errors import InputError
from nodeibl.registry import get
from nodeibl.testing import run_node

MODELS = Path(__file__).resolve().parent.parent / "graphs" / "models"


def face_vertex_agreement(mesh) -> np.ndarray:
    """cos of the angle between each face's cross-product normal and its mean vertex normal."""
    fc = M.face_cross(mesh.positions, mesh.indices)
    vn = mesh.normals[mesh.indices.astype(np.int64)].mean(axis=1)
    return (fc * vn).sum(1) / np.linalg.norm(fc, axis=1) / np.linalg.norm(vn, axis=1)


def assert_well_formed(mesh) -> None:
    assert mesh.positions.dtype == np.float32 and mesh.normals.dtype == np.float32
    assert mesh.uvs.dtype == np.float32 and mesh.indices.dtype == np.uint32
    assert np.isfinite(mesh.normals).all()
    np.testing.assert_allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)
    assert mesh.uvs.min() >= 0.0 and mesh.uvs.max() <= 1.0
    assert (np.linalg.norm(M.face_cross(mesh.positions, mesh.indices), axis=1) > 0).all()
    assert mesh.meta["triangles"] == len(mesh.indices)


# ------------------------------------------------------------------------------------- primitives


def test_sphere_vertices_on_unit_sphere_normals_equal_positions():
    m = P.sphere(24)
    assert_well_formed(m)
    np.testing.assert_allclose(np.linalg.norm(m.positions, axis=1), 1.0, atol=1e-6)
    np.testing.assert_allclose(m.normals, m.positions, atol=1e-6)
    assert len(m.indices) == 2 * 24 * 48 - 2 * 48  # pole cells are single triangles


def test_sphere_uv_follows_latlong_convention():
    m = P.sphere(16)
    x, y, z = m.positions.astype(np.float64).T
    interior = (np.abs(y) < 0.99) & (m.uvs[:, 0] > 1e-6) & (m.uvs[:, 0] < 1 - 1e-6)
    u = (1 + np.arctan2(x, -z) / np.pi) / 2
    np.testing.assert_allclose(m.uvs[interior, 0], u[interior], atol=1e-5)
    np.testing.assert_allclose(m.uvs[:, 1], 1 - np.arccos(np.clip(y, -1, 1)) / np.pi, atol=1e-5)


@pytest.mark.parametrize("name, mesh, volume, rtol", [
    ("sphere", P.sphere(64), 4 / 3 * np.pi, 5e-3),
    ("torus", P.torus(64), 2 * np.pi**2 * P.TORUS_MAJOR * P.TORUS_MINOR**2, 5e-3),
    ("cube", P.cube(), 8.0, 1e-6),
    # regular solids of circumradius 1: edge a from R, then the textbook volumes
    ("icosahedron", P.icosahedron(), 5 * (3 + 5**0.5) / 12 * (1 / np.sin(2 * np.pi / 5)) ** 3, 1e-6),
    ("dodecahedron", P.dodecahedron(), (15 + 7 * 5**0.5) / 4 * (4 / (3**0.5 * (1 + 5**0.5))) ** 3, 1e-6),
])
def test_closed_meshes_outward_with_analytic_volume(name, mesh, volume, rtol):
    assert_well_formed(mesh)
    v = M.signed_volume(mesh)
    assert v > 0, name
    assert v == pytest.approx(volume, rel=rtol)
    # CCW: the winding's normal agrees with the stored normals everywhere
    assert face_vertex_agreement(mesh).min() > 0.9
    # divergence theorem is origin-independent for a closed surface
    assert M.signed_volume(mesh, origin=(0.3, -0.2, 0.5)) == pytest.approx(v, rel=1e-5)


def test_torus_normals_point_away_from_the_tube_centre():
    m = P.torus(12)
    p = m.positions.astype(np.float64)
    ring = np.stack([p[:, 0], 0 * p[:, 1], p[:, 2]], 1)
    ring *= P.TORUS_MAJOR / np.linalg.norm(ring, axis=1, keepdims=True)
    np.testing.assert_allclose(np.linalg.norm(p - ring, axis=1), P.TORUS_MINOR, atol=1e-6)
    np.testing.assert_allclose(m.normals, (p - ring) / P.TORUS_MINOR, atol=1e-5)


def test_cube_and_polyhedra_are_flat_shaded():
    c = P.cube()
    assert (len(c.positions), len(c.indices)) == (24, 12)
    assert len(np.unique(c.normals, axis=0)) == 6
    assert M.surface_area(c) == pytest.approx(24.0)
    for m, faces in ((P.icosahedron(), 20), (P.dodecahedron(), 12)):
        assert len(np.unique(np.round(m.normals, 5), axis=0)) == faces
        np.testing.assert_allclose(np.linalg.norm(m.positions, axis=1), 1.0, atol=1e-6)
        # every face normal is exactly the triangle normal
        assert face_vertex_agreement(m).min() > 1 - 1e-6


def test_plane_faces_up_in_xz():
    m = P.plane()
    assert_well_formed(m)
    np.testing.assert_array_equal(m.positions[:, 1], 0)
    np.testing.assert_array_equal(m.normals, np.tile([0, 1, 0], (4, 1)))
    fc = M.face_cross(m.positions, m.indices)
    assert (fc[:, 1] > 0).all() and M.surface_area(m) == pytest.approx(4.0)


# ----------------------------------------------------------------------------------------- teapot


def test_teapot_data_size_and_bounds():
    cp = T.control_points()
    assert cp.shape == (32, 4, 4, 3)
    pts, patches = T.newell_data()
    assert pts.shape == (306, 3) and patches.shape == (32, 16)
    assert patches.min() == 1 and patches.max() == 306  # 1-based indices into the 306 points
    m = T.teapot(24)
    assert_well_formed(m)
    lo, hi = m.bounds
    np.testing.assert_allclose(lo, T.BOUNDS[0], atol=1e-5)
    np.testing.assert_allclose(hi, T.BOUNDS[1], atol=2e-3)  # spout tip lies inside a patch
    # Newell's extents: stands on y=0, knob at 3.15, body radius 2, handle at x=-3
    assert hi[1] == pytest.approx(3.15, abs=1e-5) and lo[1] == pytest.approx(0.0, abs=1e-6)


def test_teapot_normals_are_unit_outward_and_smooth_at_poles():
    m = T.teapot(12)
    n = m.normals
    assert np.isfinite(n).all() and np.linalg.norm(n, axis=1).min() > 0.9999
    top = np.linalg.norm(m.positions - [0, 3.15, 0], axis=1) < 1e-5
    bottom = np.linalg.norm(m.positions, axis=1) < 1e-5
    assert top.sum() > 1 and bottom.sum() > 1
    np.testing.assert_allclose(n[top], np.tile([0, 1, 0], (top.sum(), 1)), atol=1e-6)
    np.testing.assert_allclose(n[bottom], np.tile([0, -1, 0], (bottom.sum(), 1)), atol=1e-6)
    assert face_vertex_agreement(m).min() > 0.8


def test_teapot_seams_share_normals():
    """Within one part, every vertex at a given position carries the same normal (no shading seam)."""
    m = T.teapot(8, parts=("rim", "body", "bottom"))
    keys = M.position_keys(m.positions, 1e-5)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    mean = np.zeros((inv.max() + 1, 3))
    np.add.at(mean, inv, m.normals)
    counts = np.bincount(inv)
    assert (counts > 1).sum() > 20  # the u = 0 | 1 seam and the base centre keep split vertices
    np.testing.assert_allclose(m.normals, (mean / counts[:, None])[inv], atol=1e-6)


def _bezier(c: np.ndarray, t: np.ndarray) -> np.ndarray:
    s = 1 - t
    return (s**3)[:, None] * c[0] + (3 * t * s * s)[:, None] * c[1] + (3 * t * t * s)[:, None] * c[2] \
        + (t**3)[:, None] * c[3]


def test_teapot_pot_volume_matches_profile_of_revolution():
    """Rim + body + bottom, closed by the flat disc at y = 2.4, have the volume of the profile
    revolved — computed here from Newell's profile curves by 1-D quadrature, not from the mesh."""
    t = np.linspace(0, 1, 4001)
    cp = T.control_points()
    # profile: column 0 of the rim, body and bottom patches (points at angle 0, in (r=x, y))
    integral = 0.0
    for p in (0, 4, 8, 28):
        c = cp[p, :, 0, :]
        xy = _bezier(c[:, [0, 1]], t)
        r, y = xy[:, 0], xy[:, 1]
        integral += np.trapezoid(r**2 * np.gradient(y, t), t) * (1 if p != 28 else -1)
    # the cross-sections are Bezier quarter circles (k = 0.56), not circles: their area factor
    q = _bezier(np.array([[1, 0], [1, 0.56], [0.56, 1], [0, 1]], float), t)
    quarter = 0.5 * np.trapezoid(q[:, 0] * np.gradient(q[:, 1], t) - q[:, 1] * np.gradient(q[:, 0], t), t)
    reference = abs(integral) * np.pi * quarter / (np.pi / 4)
    pot = T.teapot(32, parts=("rim", "body", "bottom"))
    v = M.signed_volume(pot, origin=(0.0, 2.4, 0.0))
    assert v > 0
    assert v == pytest.approx(reference, rel=3e-3)
    lid = T.teapot(16, parts=("lid",))
    assert M.signed_volume(lid, origin=(0.0, 2.4, 0.0)) > 0


def test_teapot_subdivisions_control_resolution():
    small, big = T.teapot(4), T.teapot(8)
    assert len(big.indices) > 3.5 * len(small.indices)
    assert len(T.teapot(8, parts=("lid",)).indices) < len(big.indices) / 3


# -------------------------------------------------------------------------------------------- OBJ


def write(tmp_path: Path, text: str, name: str = "m.obj") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


QUAD_VERTS = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"


@pytest.mark.parametrize("faces, uv, normal", [
    ("f 1 2 3\nf 1 3 4\n", False, False),
    ("f 1/1 2/2 3/3\nf 1/1 3/3 4/4\n", True, False),
    ("f 1//1 2//1 3//1\nf 1//1 3//1 4//1\n", False, True),
    ("f 1/1/1 2/2/1 3/3/1\nf 1/1/1 3/3/1 4/4/1\n", True, True),
])
def test_obj_face_forms(tmp_path, faces, uv, normal):
    text = QUAD_VERTS + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\nvn 0 0 2\n" + faces
    m = load_obj(write(tmp_path, text))
    assert len(m.indices) == 2 and len(m.positions) == 4
    np.testing.assert_allclose(m.normals, np.tile([0, 0, 1], (4, 1)), atol=1e-6)  # given or recomputed
    assert m.meta["normals_recomputed"] == (0 if normal else 4)
    if uv:
        np.testing.assert_allclose(m.uvs, m.positions[:, :2])
    else:
        np.testing.assert_array_equal(m.uvs, 0)
    assert M.face_cross(m.positions, m.indices)[:, 2].min() > 0  # winding kept


def test_obj_negative_indices_polygons_and_ignored_statements(tmp_path):
    text = ("mtllib x.mtl\no thing\ng grp\ns 1\nusemtl red\n" + QUAD_VERTS + "f -4 -3 -2 -1\n"
            "v 2 0 0\nv 3 0 0\nv 3 1 0\nv 2.5 0.5 0  # concave pentagon corner\nv 2 1 0\n"
            "f -5 -4 -3 -2 -1\nl 1 2\np 3\n")
    m = load_obj(write(tmp_path, text))
    assert len(m.indices) == 2 + 3
    assert M.surface_area(m) == pytest.approx(1.0 + 0.75)  # the notch (area 1/4) stays empty
    fc = M.face_cross(m.positions, m.indices)
    assert (fc[:, 2] > 0).all()


def test_obj_concave_quad_uses_inside_diagonal(tmp_path):
    # dart: corner 3 (0.2, 0.2) is reflex; diagonal 1-3 lies outside, so 2-4 must be used
    text = "v 0 0 0\nv 1 0.2 0\nv 0.2 0.2 0\nv 0.2 1 0\nf 1 2 3 4\n"
    m = load_obj(write(tmp_path, text))
    area = 0.5 * abs((1 * 0.2 - 0.2 * 0.2) + (0.2 * 1 - 0.2 * 0.2))  # shoelace over the diagonal 1-3
    assert M.surface_area(m) == pytest.approx(area)
    assert (M.face_cross(m.positions, m.indices)[:, 2] > 0).all()


def _cross2(a: np.ndarray, b: np.ndarray) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def test_ear_clip_star_polygon():
    ang = np.arange(10) * np.pi / 5
    rad = np.where(np.arange(10) % 2 == 0, 1.0, 0.4)
    pts = np.stack([rad * np.cos(ang), rad * np.sin(ang), 0 * ang], 1)
    tris = ear_clip(pts)
    assert len(tris) == 8
    p2 = pts[:, :2]
    area = sum(0.5 * _cross2(p2[b] - p2[a], p2[c] - p2[a]) for a, b, c in tris)
    shoelace = 0.5 * np.sum(p2[:, 0] * np.roll(p2[:, 1], -1) - np.roll(p2[:, 0], -1) * p2[:, 1])
    assert area == pytest.approx(shoelace) and all(
        _cross2(p2[b] - p2[a], p2[c] - p2[a]) > 0 for a, b, c in tris)


def test_obj_unwelded_corners_get_their_own_vertex(tmp_path):
    text = QUAD_VERTS + "vt 0 0\nvt 1 0\nvt 1 1\nvt 0.5 0.5\nf 1/1 2/2 3/3\nf 1/4 3/3 4/4\n"
    m = load_obj(write(tmp_path, text))
    assert len(m.positions) == 5  # vertex 1 appears with two different uvs


def test_bunny_loads_with_recomputed_normals():
    m = load_obj(MODELS / "bunny.obj")
    assert len(m.indices) == 4968 and len(m.positions) == 2503
    assert m.meta["normals_recomputed"] == 2503
    assert m.meta["source"].endswith("bunny.obj")
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-5)
    # recomputed normals agree with the faces' winding (the scan is wound CCW from outside)
    assert np.median(face_vertex_agreement(m)) > 0.95


def test_teapot_obj_zero_normals_recomputed():
    path = MODELS / "teapot.obj"
    m = load_obj(path)
    assert len(m.indices) == 4096
    assert np.linalg.norm(m.normals, axis=1).min() > 0.9999
    # independent plain-Python parse: which (v, vn) corners point at a zero normal?
    lines = path.read_text().splitlines()
    v = np.array([line.split()[1:] for line in lines if line.startswith("v ")], float)
    vn = np.array([line.split()[1:] for line in lines if line.startswith("vn ")], float)
    faces = [[tuple(int(x) - 1 for x in c.split("//")) for c in line.split()[1:]]
             for line in lines if line.startswith("f ")]
    zero = {c for f in faces for c in f if not vn[c[1]].any()}
    assert (vn == 0).all(axis=1).sum() == 64 and len(zero) > 0
    assert m.meta["normals_recomputed"] == len(zero)
    # each recomputed normal is the area-weighted sum of the face normals around its position
    tri = np.array([[c[0] for c in f] for f in faces])
    acc = np.zeros_like(v)
    fc = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    for k in range(3):
        np.add.at(acc, tri[:, k], fc)
    expect = acc / np.linalg.norm(acc, axis=1, keepdims=True)
    for vi, _ in zero:
        at = np.linalg.norm(m.positions - v[vi], axis=1) < 1e-6
        given = np.linalg.norm(m.normals[at] - expect[vi], axis=1) < 1e-5
        assert given.any()


@pytest.mark.parametrize("text, line, fragment", [
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nbogus 1 2\nf 1 2 3\n", 4, "unknown statement 'bogus'"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\n\nf 1 2 9999\n", 5, "face vertex index 9999 out of range (file has 3 vertices)"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2\n", 4, "face needs at least 3 vertices, got 2"),
    ("v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", 2, "non-numeric value in vertex"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", 4, "non-integer face index 'x'"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", 4, "index 0 out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", 4, "index -4 out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/1 3/1\n", 4, "texture coordinate index 1 out of range"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2 3\n", 4, "malformed face"),
    ("v 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", 1, "vertex needs 3 to 7 numbers, got 2"),
])
def test_obj_malformed_lines_name_file_and_line(tmp_path, text, line, fragment):
    path = write(tmp_path, text, "broken.obj")
    with pytest.raises(InputError) as err:
        load_obj(path)
    msg = str(err.value)
    assert msg.startswith(f"broken.obj:{line}: "), msg
    assert fragment in msg, msg


def test_obj_error_line_numbers_in_large_file(tmp_path):
    tea = (MODELS / "teapot.obj").read_text().splitlines()
    first_face = next(i for i, line in enumerate(tea) if line.startswith("f "))
    tea[first_face + 10] = "f 1//1 2//2 999999//3"
    with pytest.raises(InputError, match=rf"^teapot\.obj:{first_face + 11}: face vertex index 999999 out of "
                                         r"range \(file has 2081 vertices\)"):
        load_obj(write(tmp_path, "\n".join(tea), "teapot.obj"))


def test_obj_without_faces_or_missing_file(tmp_path):
    with pytest.raises(InputError, match="no faces"):
        load_obj(write(tmp_path, "v 0 0 0\n"))
    with pytest.raises(InputError, match="cannot read"):
        load_obj(tmp_path / "nope.obj")


# ------------------------------------------------------------------------------------- transforms


def test_euler_xyz_order():
    r = M.euler_matrix((90, 90, 0))
    # X first: +Y -> +Z, then Y: +Z -> +X
    np.testing.assert_allclose(r @ [0, 1, 0], [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(M.euler_matrix((0, 0, 90)) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)


def test_transform_moves_bounds_and_normals():
    c = P.cube()
    m = M.transform(c, translate=(1, 2, 3), rotate=(0, 0, 0), scale=2.0)
    np.testing.assert_allclose(m.bounds, [[-1, 0, 1], [3, 4, 5]], atol=1e-6)
    np.testing.assert_allclose(m.normals, c.normals, atol=1e-6)  # uniform scale: normals unchanged
    assert M.signed_volume(m) == pytest.approx(64.0, rel=1e-5)
    r = M.transform(P.plane(), rotate=(90, 0, 0))
    np.testing.assert_allclose(r.normals, np.tile([0, 0, 1], (4, 1)), atol=1e-6)  # +Y -> +Z
    np.testing.assert_allclose(r.bounds, [[-1, -1, 0], [1, 1, 0]], atol=1e-6)
    rot = M.transform(T.teapot(4), rotate=(0, 90, 0))  # spout (+X) turns to -Z
    assert rot.bounds[0][2] == pytest.approx(-T.BOUNDS[1][0], abs=0.05)
    with pytest.raises(ValueError, match="> 0"):
        M.transform(c, scale=0.0)


def test_fit_unit_sphere():
    m = M.fit_unit_sphere(load_obj(MODELS / "bunny.obj"))
    p = m.positions.astype(np.float64)
    np.testing.assert_allclose((p.min(0) + p.max(0)) / 2, 0, atol=1e-6)
    assert np.linalg.norm(p, axis=1).max() == pytest.approx(1.0, abs=1e-6)


# ------------------------------------------------------------------------------------------- node


def test_node_shapes_and_stats():
    out, ctx = run_node("Mesh", shape="torus", subdivisions=8, translate=[0, 1, 0])
    m = out["mesh"]
    assert ctx.stats["triangles"] == len(m.indices) == 2 * 8 * 16
    assert ctx.stats["vertices"] == len(m.positions)
    assert ctx.stats["bounds_min"] == pytest.approx([-1, 0.75, -1], abs=1e-6)
    assert ctx.stats["bounds_max"] == pytest.approx([1, 1.25, 1], abs=1e-6)
    assert ctx.stats["normals_recomputed"] == 0
    for shape in ("sphere", "cube", "plane", "dodecahedron", "icosahedron", "teapot"):
        out, _ = run_node("Mesh", shape=shape, subdivisions=4)
        assert out["mesh"].meta["name"] == shape


def test_node_obj_relative_path_normalize_and_rotate():
    out, ctx = run_node("Mesh", base_dir=MODELS, shape="obj", path="bunny.obj", normalize=True, scale=2.0,
                        rotate=[0, 180, 0])
    m = out["mesh"]
    assert np.linalg.norm(m.positions, axis=1).max() == pytest.approx(2.0, abs=1e-5)
    assert ctx.stats["normals_recomputed"] == 2503 and ctx.messages
    assert m.meta["source"] == str(MODELS / "bunny.obj")


def test_node_check_and_bad_path(tmp_path):
    node = get("Mesh")()
    assert node.check({"shape": "obj", "path": ""}, set())
    assert node.check({"shape": "obj", "path": "a.obj"}, set()) == []
    assert node.check({"shape": "sphere", "path": ""}, set()) == []
    with pytest.raises(InputError, match="not found"):
        run_node("Mesh", base_dir=tmp_path, shape="obj", path="missing.obj")
    with pytest.raises(InputError, match="needs an OBJ file"):
        run_node("Mesh", shape="obj")
