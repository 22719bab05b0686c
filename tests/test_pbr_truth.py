"""pbr against ground truth (issue 13): the realtime split sum's lookup direction and a committed PathTrace.

`tests/data/pathtrace_ennis_metal06.npz` is PathTrace's picture (24 x 24, 2048 spp, seed 1, llvm_ad_rgb) of
a white metal sphere, roughness 0.6, under ennis (a bright window behind the sphere: the case where Karis's
n = v = r split sum fails). Regenerate it with `python tests/test_pbr_truth.py` (needs mitsuba).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nodeibl.algo import compare as cmp
from nodeibl.algo import material as mat
from nodeibl.datatypes import Cube
from nodeibl.testing import run_node

ROOT = Path(__file__).resolve().parent.parent
DATA = Path(__file__).resolve().parent / "data" / "pathtrace_ennis_metal06.npz"
CAMERA = {"yaw": 0.0, "pitch": 15.0, "distance": 3.0, "fov": 45.0}
SIZE, SUPER = 24, 4


def test_dominant_direction_numbers():
    n = np.array([[0.0, 0.0, 1.0]])
    r = np.array([[1.0, 0.0, 0.0]])
    assert np.allclose(mat.dominant_direction(n, r, 0.0), r)  # a mirror reads along R
    assert np.allclose(mat.dominant_direction(n, r, 1.0), n)  # the roughest lobe's mean is N
    f = (1 - 0.36) * (np.sqrt(1 - 0.36) + 0.36)  # Frostbite's lerp factor at alpha = 0.6^2
    want = np.array([[f, 0.0, 1 - f]]) / np.hypot(f, 1 - f)
    assert np.allclose(mat.dominant_direction(n, r, 0.6), want)


def test_horizon_lift_numbers():
    n = np.array([[0.0, 0.0, 1.0]] * 3)
    rd = np.array([[1.0, 0.0, 0.0], [np.cos(0.1), 0.0, np.sin(0.1)], [0.0, np.cos(1.2), np.sin(1.2)]])
    out = mat.horizon_lift(n, rd, 0.6)  # bound 3 x 0.36 = 1.08 rad of elevation
    want = [0.54, 0.59, 1.2]  # half way from 0 and 0.1 to the bound; 1.2 is above it
    assert np.allclose(np.arcsin(out[:, 2]), want)
    assert np.allclose(out[2], rd[2])
    assert np.allclose(np.linalg.norm(out, axis=-1), 1.0)
    assert np.allclose(mat.horizon_lift(n[:1], rd[:1], 0.0), rd[:1])  # a mirror reads along R


def _scene(roughness: float, quality: str):
    image = run_node("HDRLoad", path=str(ROOT / "graphs" / "probes" / "ennis.hdr"))[0]["image"]
    cube = run_node("CrossToCube", {"image": image}, layout="latlong", size=64)[0]["cube"]
    sphere = run_node("Mesh", shape="sphere", subdivisions=32)[0]["mesh"]
    inputs = {"mesh": sphere, "specular": cube, "diffuse": Cube(np.zeros((6, 4, 4, 3), np.float32))}
    if quality == "realtime":
        inputs["prefiltered"] = run_node("SpecularConvolve", {"cube": cube}, size=64)[0]["prefiltered"]
    obj = run_node("MaterialShader", inputs, shader="pbr", metallic=1.0, roughness=roughness,
                   quality=quality)[0]["object"]
    return obj, cube


def _realtime(quality: str) -> np.ndarray:
    obj, cube = _scene(0.6, quality)
    out, _ = run_node("RenderToFBO", {"objects": [obj], "background": cube}, width=SIZE * SUPER,
                      height=SIZE * SUPER, samples=0, format="rgba32f", **CAMERA)
    px = out["image"].pixels.astype(np.float64)
    return px.reshape(SIZE, SUPER, SIZE, SUPER, 4).mean(axis=(1, 3))


@pytest.fixture(scope="module")
def truth() -> np.ndarray:
    return np.load(DATA, allow_pickle=False)["image"].astype(np.float64)


def test_realtime_split_sum_against_the_path_tracer(truth):
    """Measured: luminance ratio 1.14, RMS 43 % with the env lights (the split sum alone: 1.81; reading
    along R, before the dominant direction: 3.0); with the horizon lift 31 %, ratio 1.10;
    with the residual's own level at the roughness (no take_out) 21 %, ratio 1.05; still off the goal here
    (README "Ground truth")."""
    _, s = cmp.compare(_realtime("realtime"), truth)
    assert s["pixels"] > 250
    assert 1.0 < s["luminance_ratio"] < 1.1
    assert s["rms"] < 0.25
    obj, cube = _scene(0.6, "realtime")
    assert obj.material["env_lights"] > 0


def test_accurate_pbr_against_the_path_tracer(truth):
    """Measured: RMS 6.0 %, luminance ratio 0.997 (48 visible-normal samples + env lights; 256 box-mip
    samples before: 6.8 %, 1.004)."""
    _, s = cmp.compare(_realtime("accurate"), truth)
    assert s["rms"] < 0.09
    assert abs(s["luminance_ratio"] - 1.0) < 0.03


def _regenerate() -> None:  # pragma: no cover - needs mitsuba, run by hand
    from nodeibl.algo import pathtrace as pt

    obj, cube = _scene(0.6, "accurate")
    out, _ = run_node("PathTrace", {"objects": [obj], "background": cube}, width=SIZE, height=SIZE, spp=2048,
                      seed=1, max_depth=16, variant="llvm_ad_rgb" if pt.find_libllvm() else "scalar_rgb", **CAMERA)
    np.savez_compressed(DATA, image=out["image"].pixels.astype(np.float32))


if __name__ == "__main__":
    _regenerate()
