"""shadow_rest = nearest: the lights past shadow_lights take the nearest shadowed light's visibility, so the
shadow catcher darkens as much as the path tracer's (issue 13)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import material as mat
from nodeibl.algo import render_gl as rg
from nodeibl.algo.camera import OrbitCamera
from nodeibl.datatypes import Object
from nodeibl.errors import InputError
from nodeibl.testing import run_node

sys.path.insert(0, str(Path(__file__).parent))
from test_render import uv_sphere  # noqa: E402


def test_fold_remainder_moves_energy_to_the_nearest_shadowed_light():
    d = np.array([[0, 1, 0], [1, 0, 0], [0.9, 0.1, 0], [0.1, 0.9, 0], [0, 0, 1.0]])
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    c = np.arange(1, 16, dtype=np.float64).reshape(5, 3)
    out = mat.fold_remainder(d, c, 2)
    assert np.allclose(out.sum(axis=0), c.sum(axis=0))  # energy kept
    assert np.all(out[2:] == 0)
    # light 2 (near +X) joins light 1, light 3 (near +Y) joins light 0; +Z is equidistant: the first
    assert np.allclose(out[1], c[1] + c[2]) and np.allclose(out[0], c[0] + c[3] + c[4])
    assert np.array_equal(mat.fold_remainder(d, c, 5), c) and np.array_equal(mat.fold_remainder(d, c, 0), c)


def test_bad_shadow_rest_is_refused():
    with pytest.raises(InputError, match="shadow_rest"):
        rg.SceneRenderer([], None, None, rg.RenderSettings(shadow_rest="sometimes"))


def test_catcher_darkening_matches_the_path_tracer(probes_dir):
    """The committed comparison (docs/accuracy.md) in miniature: a diffuse ball on the catcher under
    uffizi's 64 median-cut lights, 16 shadowed, against the path-traced ground."""
    pytest.importorskip("mitsuba")
    from nodeibl.algo import pathtrace as pt

    image = run_node("HDRLoad", path=str(probes_dir / "uffizi.hdr"))[0]["image"]
    env = run_node("CrossToCube", {"image": image}, layout="latlong", size=32)[0]["cube"]
    irr = run_node("DiffuseConvolve", {"cube": env}, method="exact", size=16)[0]["irradiance"]
    lights = run_node("MedianCut", {"image": image}, count=64)[0]["lights"]
    ball = Object(uv_sphere(rings=32), "diffuse", {**mat.DEFAULTS, "albedo": [0.8, 0.8, 0.8]}, diffuse=irr)
    cam = OrbitCamera(yaw=0.0, pitch=15.0, distance=3.0, fov=45.0)
    size = 32
    truth = pt.path_trace([ball], env, env, pt.TraceSettings(size, size, cam, spp=256, ground=True))[0]
    keep = pt.ground_coverage(cam, size, size, *ball.mesh.bounds.astype(np.float64)) > 0.999
    near = truth[..., 3] > 0.999
    for ax in (0, 1):
        near |= np.roll(near, 1, ax) | np.roll(near, -1, ax)
    keep &= ~near
    sky = pt.sky(env, cam, size, size) @ mat.LUMINANCE
    lost = float((sky - truth[..., :3] @ mat.LUMINANCE)[keep].sum())  # unbiased, unlike the clipped alpha
    dark = {}
    for rest in ("nearest", "unshadowed"):
        s = rg.RenderSettings(4 * size, 4 * size, 0, "rgba32f", cam, ground=True, shadow_lights=16,
                              shadow_rest=rest)
        img = rg.render_scene([ball], env, lights, s).reshape(size, 4, size, 4, 4).mean(axis=(1, 3))
        dark[rest] = float((sky - img[..., :3] @ mat.LUMINANCE)[keep].sum()) / lost
    assert abs(dark["nearest"] - 1) < 0.2
    assert abs(dark["nearest"] - 1) < 0.5 * abs(dark["unshadowed"] - 1)


def test_cluster_lights_keeps_energy_and_spreads_the_centres():
    rng = np.random.default_rng(3)
    d = rng.normal(size=(64, 3))
    d[:, 1] = np.abs(d[:, 1])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    c = rng.random((64, 3)) ** 4
    c[:4] *= 50.0  # four bright "windows" close together near the zenith
    d[:4] = [[0.05, 1, 0], [0, 1, 0.05], [-0.05, 1, 0], [0, 1, -0.05]]
    d[:4] /= np.linalg.norm(d[:4], axis=1, keepdims=True)
    order = mat.shadow_order(c)
    d, c = d[order], c[order]
    out_d, out_c = mat.cluster_lights(d, c, 16)
    assert np.allclose(out_c.sum(axis=0), c.sum(axis=0))  # energy kept
    assert np.all(out_c[16:] == 0) and np.allclose(np.linalg.norm(out_d[:16], axis=1), 1.0)
    # every light's colour went to the centre nearest to it
    near = np.argmax(d @ out_d[:16].T, axis=1)
    sums = np.zeros((16, 3))
    np.add.at(sums, near, c)
    assert np.allclose(sums, out_c[:16])
    same_d, same_c = mat.cluster_lights(d, c, 64)
    assert np.array_equal(same_c, c) and np.array_equal(same_d, d)


def test_cluster_centres_reach_the_low_light_that_nearest_folds_upward(probes_dir):
    """Grace's 16 strongest lights are high windows: `nearest` folds every low light onto them, so the
    ground under an object loses all its light (a black disc); the clusters keep low directions."""
    from nodeibl.algo import render_ref as rr

    hdr = run_node("HDRLoad", path=str(probes_dir / "grace.hdr"))[0]["image"]
    lights = run_node("MedianCut", {"image": hdr}, count=64)[0]["lights"]
    split_c = rr.LightSplit.make(lights, 16, "cluster")
    split_n = rr.LightSplit.make(lights, 16, "nearest")
    assert split_c.k == split_n.k == 16
    assert np.allclose(split_c.colors.sum(axis=0), split_n.colors.sum(axis=0))
    # the lowest shadowed direction: clusters reach lower elevations than the 16 strongest lights
    assert split_c.directions[:16, 1].min() < split_n.directions[:16, 1].min()
