"""Two-interface glass on flat-faced closed meshes (issue 13 follow-up): light trapped by total internal
reflection at the exit. A convex polyhedron is traced exactly here (planes; every internal bounce), so the
real-time model is checked against it without the path tracer, and against the path tracer when present."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import material as mat
from nodeibl.algo import render_gl as rg
from nodeibl.algo import shapes
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import latlong_to_cube, sample_cube
from nodeibl.datatypes import Cube, Object

ROOT = Path(__file__).resolve().parent.parent
CAM = OrbitCamera(yaw=0.0, pitch=15.0, distance=3.0, fov=45.0)  # docs/make_accuracy.py's camera
ETA = 1 / 1.5
SIZE = 48


@pytest.fixture(scope="module")
def uffizi() -> Cube:
    import OpenImageIO as oiio

    probe = oiio.ImageBuf(str(ROOT / "graphs/probes/uffizi.hdr")).get_pixels(oiio.FLOAT)
    return Cube(latlong_to_cube(probe[..., :3], 64))


def _planes(mesh) -> tuple[np.ndarray, np.ndarray]:
    p = mesh.positions.astype(np.float64)
    tri = p[mesh.indices.astype(np.int64)]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return n, np.sum(n * tri[:, 0], axis=1)


def _leave(planes, p: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where rays inside a convex polyhedron leave it: (point, outward face normal)."""
    n, off = planes
    den = d @ n.T
    s = (off[None] - p @ n.T) / np.where(den > 1e-12, den, 1.0)
    s = np.where(den > 1e-12, s, np.inf)
    j = s.argmin(axis=1)
    return p + d * s[np.arange(len(d)), j][:, None], n[j]


def trace_polyhedron(mesh, cube: Cube, size: int = SIZE, bounces: int = 60):
    """(coverage mask, the real-time model, the exact light) at pixel centres for `refraction` (dielectric
    Fresnel) on a convex polyhedron: the model takes the exact exit and `exit_radiance` there; the exact
    light follows every internal reflection (convex: what leaves never comes back)."""
    def env(d):
        return sample_cube(cube.faces, d)[..., :3].astype(np.float64)

    planes = _planes(mesh)
    n, off = planes
    d = CAM.ray_directions(size, size, (0.5, 0.5)).reshape(-1, 3)
    o = CAM.eye
    den = d @ n.T
    s = (off[None] - o @ n.T) / np.where(den == 0, 1e-30, den)
    t_in = np.where(den < 0, s, -np.inf).max(axis=1)
    hit = t_in < np.where(den > 0, s, np.inf).min(axis=1)
    d = d[hit]
    n1 = n[np.where(den[hit] < 0, s[hit], -np.inf).argmax(axis=1)]
    p = o + d * t_in[hit][:, None]
    f1 = mat.dielectric_fresnel(np.clip(-np.sum(d * n1, axis=1), 0, 1), ETA)[:, None]
    front = f1 * env(mat.reflect(d, n1))
    t1 = mat.refract(d, n1, ETA)
    p2, n2 = _leave(planes, p, t1)
    model = front + (1 - f1) * mat.exit_radiance(env, t1, n2, ETA, p2=p2, leave=lambda q, r: _leave(planes, q, r))
    acc, w, dd, pp, nn = np.zeros((len(d), 3)), np.ones((len(d), 1)), t1, p2, n2
    for _ in range(bounces):
        c = np.clip(np.sum(dd * nn, axis=1), 0, 1)
        f = mat.dielectric_fresnel(c, 1 / ETA)[:, None]
        t = mat.refract(dd, -nn, 1 / ETA)
        tir = (np.sum(t * t, axis=1) == 0)[:, None]
        acc += np.where(tir, 0.0, w * (1 - f) * env(np.where(tir, nn, t)))
        w = w * np.where(tir, 1.0, f)
        dd = mat.reflect(dd, -nn)
        pp, nn = _leave(planes, pp, dd)
    exact = front + (1 - f1) * acc
    mask = hit.reshape(size, size)
    img_m, img_e = np.zeros((size, size, 3)), np.zeros((size, size, 3))
    img_m[mask], img_e[mask] = model, exact
    return mask, img_m, img_e


def _glass(mesh, cube: Cube) -> Object:
    return Object(mesh, "refraction", {**mat.DEFAULTS, "eta": ETA, "fresnel": "dielectric"}, specular=cube)


def _gl(mesh, cube: Cube, size: int = SIZE) -> np.ndarray:
    s = rg.RenderSettings(width=size, height=size, samples=0, format="rgba32f", camera=CAM)
    return rg.render_scene([_glass(mesh, cube)], None, None, s)


def _interior(mask: np.ndarray) -> np.ndarray:
    out = mask.copy()
    for ax in (0, 1):
        out &= np.roll(mask, 1, ax) & np.roll(mask, -1, ax)
    return out


def test_trapped_light_is_the_environment_mean():
    """An exit past the critical angle shows the environment's mean radiance, not env(R2) (the seed)."""
    a = np.array([0.0, 1.0, 0.0])

    def sky(d):
        return np.exp(3.0 * (d @ a))[..., None] * np.array([1.0, 0.5, 0.25])

    tir = np.array([[0.0, 0.8, 0.6]])  # sin 0.8 * 1.5 > 1
    n = np.array([[0.0, 0.0, 1.0]])
    out = mat.exit_radiance(sky, tir, n, ETA)
    mean = mat.mean_radiance(sky)
    assert np.allclose(out, mean)
    exact = np.sinh(3.0) / 3.0  # the mean of exp(3 y) over the sphere
    assert abs(mean[0] / exact - 1) < 1e-3
    assert abs(out[0, 0] / sky(np.array([[0.0, 0.8, -0.6]]))[0, 0] - 1) > 0.5  # env(R2) is far off


@pytest.mark.parametrize("shape", ["cube", "icosahedron"])
def test_gl_matches_the_model_on_flat_faces(shape, uffizi):
    """GL's marches find the exact flat exits (the first and every later hit) and shade them as
    `exit_radiance` does. Where a ray passes near an edge of the mesh (a thin line in the image for each
    hit) the march's bilinear, pixel-sized face buffers pick the other face: 7-16 % of the pixels."""
    mesh = shapes.make(shape)
    size = 96
    mask, model, _ = trace_polyhedron(mesh, uffizi, size)
    gl = _gl(mesh, uffizi, size)
    keep = _interior(mask) & _interior(gl[..., 3] == 1)
    err = np.abs(gl[..., :3] - model).sum(-1) / np.maximum(model.sum(-1), 1e-3)
    assert keep.sum() > 1500
    assert np.median(err[keep]) < 0.01
    assert np.mean(err[keep] < 0.05) > 0.7  # 0.93 (cube), 0.84 (icosahedron)
    q = (gl[keep][:, :3] @ mat.LUMINANCE).sum() / (model[keep] @ mat.LUMINANCE).sum()
    assert abs(q - 1) < 0.06, q  # 1.02, 0.99


@pytest.mark.parametrize("shape", ["icosahedron", "cube", "dodecahedron"])
def test_flat_faced_glass_luminance_near_the_exact_light(shape, uffizi):
    """The model's luminance over the exact light (every internal bounce) of a convex polyhedron: with
    env(R2) at trapped exits and the sphere fit for the bounces, the icosahedron was 2.45x (R2 sees
    uffizi's bright ceiling), the cube 0.72x; with the hits found through the geometry 0.99-1.06."""
    mask, model, exact = trace_polyhedron(shapes.make(shape), uffizi)
    q = float((model[mask] @ mat.LUMINANCE).sum() / (exact[mask] @ mat.LUMINANCE).sum())
    assert 0.9 < q < 1.1, q


def test_icosahedron_against_the_path_tracer(uffizi):
    """What the issue saw: PathTrace (Mitsuba) against RenderToFBO, 24^2 at 64 spp; was 2.75x."""
    pytest.importorskip("mitsuba")
    from nodeibl.algo import compare as cmp
    from nodeibl.algo import pathtrace as pt

    size = 24
    o = _glass(shapes.make("icosahedron"), uffizi)
    truth, _ = pt.path_trace([o], None, uffizi, pt.TraceSettings(size, size, CAM, spp=64, max_depth=16))
    s = rg.RenderSettings(width=4 * size, height=4 * size, samples=0, format="rgba32f", camera=CAM)
    rt = rg.render_scene([o], None, None, s).reshape(size, 4, size, 4, 4).mean(axis=(1, 3))
    q = cmp.compare(rt, truth)[1]["luminance_ratio"]
    assert 0.8 < q < 1.3, q
    # the exact tracer above agrees with Mitsuba: the model's error is the model's
    mask, _, exact = trace_polyhedron(o.mesh, uffizi, 4 * size)
    exact = exact.reshape(size, 4, size, 4, 3).mean(axis=(1, 3))
    keep = truth[..., 3] > 0.999
    q_exact = (exact[keep] @ mat.LUMINANCE).sum() / (truth[keep][:, :3] @ mat.LUMINANCE).sum()
    assert abs(q_exact - 1) < 0.1, q_exact


def test_only_spheres_leave_the_hops_out():
    """A sphere's exit never lies past the critical angle: its shader skips the hops and the front-face pass."""
    from nodeibl.algo import mesh as meshalgo
    from nodeibl.testing import run_node

    moved = run_node("Mesh", shape="sphere", subdivisions=32, translate=(1.0, 2.0, 3.0), scale=2.0)[0]["mesh"]
    assert meshalgo.is_sphere(moved)
    for shape in ("cube", "icosahedron", "torus", "teapot"):
        assert not meshalgo.is_sphere(shapes.make(shape, 8))
    squashed = type(moved)(moved.positions * np.array([1.0, 1.2, 1.0]), moved.normals, moved.uvs, moved.indices)
    assert not meshalgo.is_sphere(squashed)
