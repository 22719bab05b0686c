"""HDRLoad's LDR colourspaces and EXIF, and MergeExposures (response recovery and merging)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nodeibl.algo import merge as mg
from nodeibl.datatypes import Curve, Image
from nodeibl.errors import InputError
from nodeibl.io.images import read_image, srgb_to_linear
from nodeibl.testing import run_node
from tests.conftest import PROBES

TIMES = [2.0 ** (2 * j) for j in range(-3, 4)]  # 7 exposures two stops apart


def _write(path, data, **attrs):
    import OpenImageIO as oiio

    fmt = oiio.UINT16 if data.dtype == np.uint16 else oiio.FLOAT if data.dtype == np.float32 else oiio.UINT8
    spec = oiio.ImageSpec(data.shape[1], data.shape[0], data.shape[2], fmt)
    for k, v in attrs.items():
        spec.attribute(k, v)
    out = oiio.ImageOutput.create(str(path))
    assert out.open(str(path), spec)
    assert out.write_image(data)
    out.close()
    return path


_log_rms = mg.log_luminance_rms


@pytest.fixture(scope="module")
def brackets():
    radiance, _ = read_image(PROBES / "uffizi.hdr", 1 << 30)
    radiance = radiance[:, :, :3]
    shots = mg.synthetic_brackets(radiance, TIMES)
    zi = np.stack([s.reshape(-1, 3) for s in shots])
    recoverable = ((zi > 0) & (zi < 255)).any(axis=0).all(axis=1).reshape(radiance.shape[:2])
    return radiance, shots, recoverable


# ------------------------------------------------------------------------------------- HDRLoad


@pytest.mark.parametrize("ext", ["png", "tif", "jpg"])
def test_colorspaces_of_8bit_files(tmp_path, ext):
    data = np.tile(np.array([0, 64, 128, 255], np.uint8)[None, :, None], (2, 1, 3))
    path = _write(tmp_path / f"x.{ext}", data)
    z = data / 255.0
    tol = 0 if ext != "jpg" else 0.03
    for cs, want in (("auto", srgb_to_linear(z)), ("srgb", srgb_to_linear(z)), ("linear", z), ("raw", z)):
        out, ctx = run_node("HDRLoad", path=str(path), colorspace=cs)
        assert np.allclose(out["image"].pixels, want, atol=tol + 1e-6), cs
        assert out["image"].meta["colorspace"] == ("srgb" if cs == "auto" else cs)
        assert ctx.stats["colorspace"] == out["image"].meta["colorspace"]


def test_16bit_auto_is_srgb_and_float_tiff_is_linear(tmp_path):
    d16 = np.full((2, 3, 3), 32768, np.uint16)
    out, _ = run_node("HDRLoad", path=str(_write(tmp_path / "a.png", d16)))
    assert np.allclose(out["image"].pixels, srgb_to_linear(np.float32(32768 / 65535)), atol=1e-6)
    assert out["image"].meta["bits"] == 16
    raw, _ = run_node("HDRLoad", path=str(tmp_path / "a.png"), colorspace="raw")
    assert np.allclose(raw["image"].pixels, 32768 / 65535, atol=1e-7)
    f = np.full((2, 3, 3), 4.5, np.float32)  # above 1: must not be clipped or decoded
    out, _ = run_node("HDRLoad", path=str(_write(tmp_path / "f.tif", f)))
    assert out["image"].meta["colorspace"] == "linear"
    assert np.allclose(out["image"].pixels, 4.5)


def test_exif_camera_settings(tmp_path):
    data = np.full((4, 4, 3), 100, np.uint8)
    path = _write(tmp_path / "shot.jpg", data, ExposureTime=1 / 60, FNumber=8.0,
                  **{"Exif:PhotographicSensitivity": 200})
    out, ctx = run_node("HDRLoad", path=str(path))
    assert ctx.stats["exposure_time"] == pytest.approx(1 / 60, rel=1e-3)
    assert ctx.stats["f_number"] == 8.0 and ctx.stats["iso"] == 200
    plain, ctx = run_node("HDRLoad", path=str(_write(tmp_path / "plain.png", data)))
    assert "exposure_time" not in ctx.stats and "exposure_time" not in plain["image"].meta


def test_unknown_colorspace_is_refused(tmp_path):
    path = _write(tmp_path / "x.png", np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(InputError, match="colorspace"):
        read_image(path, 1 << 30, "log")


# ------------------------------------------------------------------------------- merge maths


def test_parse_times():
    assert mg.parse_times("1/60, 1/15 0.25;1") == pytest.approx([1 / 60, 1 / 15, 0.25, 1.0])
    for bad in ("1/0", "-1", "fast", "0"):
        with pytest.raises(ValueError, match="exposure time"):
            mg.parse_times(bad)


def test_weights():
    w = mg.weights("hat")
    assert w[0] == w[255] == 0 and w[1] == 1 and w[127] == 127 and w[128] == 127 and w[254] == 1
    g = mg.weights("gaussian")
    assert g[0] == g[255] == 0 and g[1] > 0 and g.max() == pytest.approx(1.0, abs=1e-4)
    assert np.array_equal(mg.weights("auto", response="robertson"), g)
    assert np.array_equal(mg.weights("auto", response="debevec"), w)


def test_known_curves_recover_exact_radiance():
    """srgb/linear responses invert exactly where a pixel is unclipped in every bracket."""
    e = np.geomspace(0.02, 0.2, 40).reshape(4, 10, 1).repeat(3, axis=2)
    times = [1.0, 2.0, 4.0]
    for name, encode in (("linear", lambda x: x), ("srgb", lambda x: np.asarray(
            np.where(x <= 0.0031308, 12.92 * x, 1.055 * x ** (1 / 2.4) - 0.055)))):
        codes = [np.clip(encode(e * t), 0, 1) for t in times]  # unquantised codes
        out, _, _ = mg.merge_exposures(codes, times, name)
        assert np.allclose(out, e, rtol=1e-3)


def test_debevec_beats_opencv_and_meets_the_goal(brackets):
    """The issue's goal: 8-bit brackets through a non-sRGB curve, 7 exposures 2 stops apart."""
    import cv2  # opencv-python-headless (dev extra) is the judge
    radiance, shots, rec = brackets
    ours, _, _ = mg.merge_exposures([s / 255.0 for s in shots], TIMES, "debevec")
    bgr = [np.ascontiguousarray(s[:, :, ::-1]) for s in shots]
    t = np.array(TIMES, np.float32)
    curve = cv2.createCalibrateDebevec().process(bgr, t)
    theirs = cv2.createMergeDebevec().process(bgr, t, curve)[:, :, ::-1]
    e_ours, e_cv = _log_rms(ours, radiance, rec), _log_rms(theirs, radiance, rec)
    assert rec.mean() > 0.99
    assert e_ours <= 0.05
    assert e_ours <= e_cv, (e_ours, e_cv)


def test_recovered_curve_follows_the_true_response(brackets):
    radiance, shots, _ = brackets
    _, curve, _ = mg.merge_exposures([s / 255.0 for s in shots], TIMES, "debevec")
    x = np.linspace(0, 8, 400001)
    z = np.arange(256) / 255
    true_inv = np.interp(z, mg.filmic_response(x), x)  # X(z) up to a scale
    sel = slice(10, 246)
    ratio = np.log(curve[sel, 1]) - np.log(true_inv[sel])
    assert np.std(ratio) < 0.03  # a constant ratio = the right shape
    assert np.all(np.diff(curve[:, 1]) >= 0)


def test_robertson_matches_opencv_and_the_curves_are_ordered(brackets):
    """Robertson recovers a usable curve (as good as OpenCV's); assuming sRGB for a non-sRGB camera is
    measurably worse than recovering the curve, and assuming linear worse still."""
    import cv2
    radiance, shots, rec = brackets
    codes = [s / 255.0 for s in shots]
    errs = {r: _log_rms(mg.merge_exposures(codes, TIMES, r)[0], radiance, rec) for r in mg.RESPONSES}
    assert errs["debevec"] < errs["srgb"] < errs["linear"]
    assert errs["robertson"] < errs["linear"]
    bgr = [np.ascontiguousarray(s[:, :, ::-1]) for s in shots]
    t = np.array(TIMES, np.float32)
    theirs = cv2.createMergeRobertson().process(bgr, t, cv2.createCalibrateRobertson().process(bgr, t))
    assert errs["robertson"] <= _log_rms(theirs[:, :, ::-1], radiance, rec) * 1.02


# --------------------------------------------------------------------------------------- node


def _images(shots, colorspace="srgb", times=None):
    out = []
    for i, s in enumerate(shots):
        z = s / 255.0
        px = srgb_to_linear(z) if colorspace == "srgb" else z.astype(np.float32)
        meta = {"colorspace": colorspace, "path": f"b{i}.png"}
        if times:
            meta["exposure_time"] = times[i]
        out.append(Image(px, meta))
    return out


def test_node_undoes_hdrload_srgb_decoding(brackets):
    radiance, shots, rec = brackets
    a, ctx = run_node("MergeExposures", {"images": _images(shots, "srgb")},
                      exposure_times=", ".join(f"{t:g}" for t in TIMES))
    b, _ = run_node("MergeExposures", {"images": _images(shots, "raw", TIMES)})  # times from EXIF meta
    assert np.allclose(a["image"].pixels, b["image"].pixels, rtol=1e-4)
    assert _log_rms(a["image"].pixels, radiance, rec) < 0.05
    assert isinstance(a["response"], Curve) and a["response"].y.shape == (256, 3)
    assert ctx.stats["brackets"] == 7 and ctx.stats["stops_spanned"] == 12
    assert a["image"].meta["colorspace"] == "linear"


def test_node_absolute_scale_with_srgb_response():
    e = np.full((2, 2, 3), 0.1, np.float32)
    shots = [np.rint(np.asarray(np.where(e * t <= 0.0031308, 12.92 * e * t, 1.055 * (e * t) ** (1 / 2.4) - 0.055))
                     * 255).astype(np.uint8) for t in (1.0, 2.0)]
    out, _ = run_node("MergeExposures", {"images": _images(shots, "raw")}, exposure_times="1, 2", response="srgb")
    assert np.allclose(out["image"].pixels, 0.1, rtol=0.02)  # absolute radiance, not just relative


def test_node_refusals(brackets):
    _, shots, _ = brackets
    imgs = _images(shots[:3], "raw")
    with pytest.raises(InputError, match="at least two"):
        run_node("MergeExposures", {"images": imgs[:1]}, exposure_times="1")
    with pytest.raises(InputError, match="2 times for 3 images"):
        run_node("MergeExposures", {"images": imgs}, exposure_times="1, 2")
    with pytest.raises(InputError, match="no EXIF ExposureTime"):
        run_node("MergeExposures", {"images": imgs})
    with pytest.raises(InputError, match="exposure_times.*'abc'"):
        run_node("MergeExposures", {"images": imgs}, exposure_times="1, abc, 2")
    small = Image(np.zeros((4, 4, 3), np.float32), {"colorspace": "raw"})
    with pytest.raises(InputError, match="same size"):
        run_node("MergeExposures", {"images": [imgs[0], small]}, exposure_times="1, 2")


def test_clipped_everywhere_pixels_use_the_extreme_brackets():
    e = np.array([[[1e-6] * 3, [1e6] * 3, [0.05] * 3]], np.float32)
    codes = [np.clip(e * t, 0, 1) for t in (1.0, 4.0)]
    out, _, info = mg.merge_exposures(codes, [1.0, 4.0], "linear")
    assert info["pixels_saturated_everywhere"] == 1 and info["pixels_dark_everywhere"] == 1
    assert math.isclose(out[0, 1, 0], 1.0, rel_tol=1e-3)  # saturated: shortest bracket, code 1 / t 1
    assert out[0, 0, 0] < 1e-2 and math.isclose(out[0, 2, 0], 0.05, rel_tol=0.02)


def test_16bit_brackets_merge_at_least_as_well(brackets):
    radiance, shots8, rec = brackets
    shots16 = mg.synthetic_brackets(radiance, TIMES, bits=16)
    e8 = _log_rms(mg.merge_exposures([s / 255.0 for s in shots8], TIMES, "debevec")[0], radiance, rec)
    e16 = _log_rms(mg.merge_exposures([s / 65535.0 for s in shots16], TIMES, "debevec")[0], radiance, rec)
    assert e16 <= e8 * 1.05 and e16 < 0.05


def test_response_curve_is_written_as_json(tmp_path, brackets):
    import json

    from nodeibl.writers import write_value

    _, shots, _ = brackets
    out, _ = run_node("MergeExposures", {"images": _images(shots[:3], "raw")}, exposure_times="0.125, 0.5, 2")
    curve = out["response"]
    doc = json.loads(write_value(curve, tmp_path / "response.json").read_text())
    assert len(doc["x"]) == 256 and np.allclose(doc["y"], curve.y) and doc["kind"] == "camera_response"
    assert curve(0.5, 1) == pytest.approx(float(np.interp(0.5, curve.x, curve.y[:, 1])))
    with pytest.raises(InputError, match=r"\.json"):
        write_value(curve, tmp_path / "response.png")


def test_exif_aperture_and_iso_scale_the_exposure():
    """Same time, one stop more light through the aperture and one stop more ISO = t x 4."""
    e = np.full((2, 2, 3), 0.05, np.float32)
    shots = [np.clip(e * k, 0, 1) for k in (1.0, 4.0)]
    imgs = [Image(s, {"colorspace": "raw", "exposure_time": 0.5, "f_number": n, "iso": iso})
            for s, n, iso in zip(shots, (8.0, 8.0 / math.sqrt(2)), (100, 200), strict=True)]
    out, ctx = run_node("MergeExposures", {"images": imgs}, response="linear")
    assert ctx.stats["exposure_times"] == pytest.approx([0.5, 2.0])
    assert np.allclose(out["image"].pixels, 0.1, rtol=0.02)


def test_log_luminance_rms_ignores_global_scale_and_measures_log_error() -> None:
    truth = np.array([[[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]], np.float32)
    mask = np.ones((1, 2), bool)
    assert mg.log_luminance_rms(truth * 8.0, truth, mask) == pytest.approx(0.0, abs=1e-6)
    est = truth * np.array([1.0, np.e ** 2], np.float32)[None, :, None]  # ln errors 0 and 2: mean 1, rms 1
    assert mg.log_luminance_rms(est, truth, mask) == pytest.approx(1.0, rel=1e-5)
    assert mg.log_luminance_rms(est, truth, np.array([[True, False]])) == pytest.approx(0.0, abs=1e-6)
