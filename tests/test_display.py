"""DisplayTransform (OpenColorIO): matches OCIO's exact CPU processor, an independent sRGB check,
alpha and grey handling, display-referred output, clear errors listing the choices."""

from __future__ import annotations

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import ocio
from nodeibl.datatypes import Image
from nodeibl.errors import InputError
from nodeibl.registry import get
from nodeibl.testing import run_node
from tests.conftest import PROBES

ACES_SDR = "ACES 2.0 - SDR 100 nits (Rec.709)"


def probe_pixels() -> np.ndarray:
    px = oiio.ImageBuf(str(PROBES / "grace.hdr")).get_pixels(oiio.FLOAT)[::2, ::2, :3]
    return np.ascontiguousarray(px, np.float32)


def test_aces2_sdr_view_equals_ocio_exact_cpu_processor(monkeypatch):
    monkeypatch.delenv("OCIO", raising=False)
    px = probe_pixels()
    ramp = np.geomspace(1e-4, 1e3, 64, dtype=np.float32)
    test = np.concatenate([px.reshape(-1, 3), np.stack([ramp, ramp * 0.5, ramp * 0.1], 1)])[None]
    out, ctx = run_node("DisplayTransform", {"image": Image(test)}, view=ACES_SDR)
    sel = ocio.resolve(view=ACES_SDR)
    assert (sel.config, sel.display, sel.colorspace) == ("ocio://default", "sRGB - Display", "scene_linear")
    ref = ocio.apply(sel, test, exact=True)  # OCIO's unoptimised CPU processor
    got = out["image"].pixels
    assert np.abs(got - ref).max() <= 2e-3
    assert 0.2 < got.max() <= 1.0 + 1e-4 and got.min() >= -1e-4  # an SDR view: display range
    assert np.all(np.diff(got[0, -64:, 1]) >= -1e-6)  # monotonic on a grey-ish ramp
    assert ctx.stats["view"] == ACES_SDR


def test_untonemapped_srgb_view_is_the_srgb_curve():
    """Independent of OCIO: Linear Rec.709 through 'Un-tone-mapped' on sRGB is the clipped sRGB encoding."""
    x = np.linspace(0.0, 1.0, 101, dtype=np.float32)
    img = np.stack([x, x[::-1], np.full_like(x, 0.18)], axis=1)[None]
    out, _ = run_node("DisplayTransform", {"image": Image(img)}, config="ocio://default",
                      display="sRGB - Display", view="Un-tone-mapped", colorspace="Linear Rec.709 (sRGB)")
    srgb = np.where(img <= 0.0031308, img * 12.92, 1.055 * np.power(img, 1 / 2.4) - 0.055)
    np.testing.assert_allclose(out["image"].pixels, srgb, atol=2e-3)


def test_output_is_display_referred_and_alpha_passes_through():
    alpha = np.linspace(0, 1, 16, dtype=np.float32).reshape(4, 4, 1)
    rgba = np.concatenate([np.full((4, 4, 3), 0.5, np.float32), alpha], axis=2)
    out, _ = run_node("DisplayTransform", {"image": Image(rgba, {"path": "x"})}, config="ocio://default")
    img = out["image"]
    assert img.display_referred and img.meta["ocio"]["view"] == ACES_SDR and img.meta["path"] == "x"
    np.testing.assert_array_equal(img.pixels[..., 3], rgba[..., 3])
    grey, _ = run_node("DisplayTransform", {"image": Image(np.full((2, 2, 1), 0.18, np.float32))},
                       config="ocio://default")
    rgb, _ = run_node("DisplayTransform", {"image": Image(np.full((2, 2, 3), 0.18, np.float32))},
                      config="ocio://default")
    assert grey["image"].channels == 1  # grey is transformed as (v, v, v) and kept grey
    np.testing.assert_allclose(grey["image"].pixels[..., 0], rgb["image"].pixels[..., 0], atol=1e-6)


def test_look_changes_the_result_and_nan_is_zeroed():
    px = np.array([[[0.9, 0.02, 0.01], [np.nan, 1.0, 1.0]]], np.float32)
    plain, ctx = run_node("DisplayTransform", {"image": Image(px)}, config="ocio://default")
    looked, _ = run_node("DisplayTransform", {"image": Image(px)}, config="ocio://default",
                         look="ACES 1.3 Reference Gamut Compression", colorspace="Linear Rec.2020")
    assert ctx.stats["non_finite"] == 1 and np.isfinite(plain["image"].pixels).all()
    assert not np.allclose(plain["image"].pixels, looked["image"].pixels, atol=1e-4)


@pytest.mark.parametrize("field, value, listed", [
    ("display", "Nope", "sRGB - Display"),
    ("view", "Nope", ACES_SDR),
    ("look", "Nope", "ACES 1.3 Reference Gamut Compression"),
    ("colorspace", "Nope", "ACEScg"),
    ("config", "/no/such/config.ocio", "cannot load OCIO config"),
])
def test_bad_names_are_one_line_errors_listing_choices(field, value, listed):
    img = Image(np.zeros((2, 2, 3), np.float32))
    params = {"config": "ocio://default", field: value}
    with pytest.raises(InputError) as exc:
        run_node("DisplayTransform", {"image": img}, **params)
    msg = str(exc.value)
    assert "DisplayTransform" in msg and listed in msg and "\n" not in msg
    problems = get("DisplayTransform")().check({**get("DisplayTransform").defaults(), **params}, {"image"})
    assert len(problems) == 1 and listed in problems[0]


def test_blank_config_follows_ocio_env(monkeypatch, tmp_path):
    monkeypatch.setenv("OCIO", str(tmp_path / "missing.ocio"))
    with pytest.raises(ocio.OcioError, match="missing.ocio"):
        ocio.resolve()
    monkeypatch.delenv("OCIO")
    assert ocio.config_name("") == "ocio://default"
    ch = ocio.choices("ocio://default")
    assert ACES_SDR in ch.views["sRGB - Display"] and "scene_linear" in ch.colorspaces
