"""`nodeibl bake`: the bundle's files, their numbers against the nodes, the SH snippet, and errors."""

from __future__ import annotations

import math
import re

import numpy as np
import OpenImageIO as oiio
import pytest

from nodeibl.algo import cubemap, specular
from nodeibl.algo import sh as shm
from nodeibl.bake import FILES, prescaled_sh
from nodeibl.cli import main
from nodeibl.io import ktx2
from tests.conftest import PROBES
from tests.test_ktx2 import parse

ARGS = ["--skybox-size", "32", "--specular-size", "16", "--irradiance-size", "8", "--samples", "16"]


@pytest.fixture(scope="module")
def bundle(tmp_path_factory):
    out = tmp_path_factory.mktemp("bake")
    assert main(["bake", str(PROBES / "uffizi.hdr"), "-o", str(out), *ARGS]) == 0
    return out


def test_bundle_files_and_ktx2_headers(bundle):
    assert sorted(p.name for p in bundle.iterdir()) == sorted(FILES)
    spec = parse((bundle / "specular.ktx2").read_bytes())
    assert (spec["faceCount"], spec["levelCount"], spec["pixelWidth"], spec["vkFormat"]) == (6, 5, 16, 97)
    assert [length for _, length, _ in spec["levels"]] == [6 * (16 >> p) ** 2 * 8 for p in range(5)]
    sky = parse((bundle / "skybox.ktx2").read_bytes())
    assert (sky["levelCount"], sky["pixelWidth"]) == (1, 32)
    irr = parse((bundle / "irradiance.ktx2").read_bytes())
    assert (irr["levelCount"], irr["pixelWidth"]) == (1, 8)
    back = ktx2.read_cube(bundle / "specular.ktx2")
    assert back.roughness == pytest.approx([p / 4 for p in range(5)])


def test_bake_json_rebuilds_the_same_specular_file(bundle, tmp_path):
    """The bundle comes from a normal graph: `run` of the saved graph writes byte-identical KTX2."""
    again = tmp_path / "spec.ktx2"
    assert main(["run", str(bundle / "bake.json"), "--node", "spec.prefiltered", "-o", str(again)]) == 0
    assert again.read_bytes() == (bundle / "specular.ktx2").read_bytes()


def _glsl_coefficients(text: str) -> np.ndarray:
    rows = re.findall(r"vec3\(([-\d.e+]+), ([-\d.e+]+), ([-\d.e+]+)\)", text)
    return np.array(rows, dtype=np.float64)


def test_sh_snippet_evaluates_to_the_irradiance_cube(bundle):
    import json

    doc = json.loads((bundle / "sh.json").read_text())
    raw = np.array(doc["coefficients"])
    pre = _glsl_coefficients((bundle / "sh.glsl").read_text())
    assert pre.shape == (9, 3)
    np.testing.assert_allclose(pre, np.array(doc["prescaled"]), rtol=1e-7, atol=1e-12)
    n = cubemap.face_directions(8)
    x, y, z = n[..., 0:1], n[..., 1:2], n[..., 2:3]
    poly = [1.0, y, z, x, y * x, y * z, 3 * z * z - 1, z * x, x * x - y * y]
    shader = sum(pre[i] * poly[i] for i in range(9))
    np.testing.assert_allclose(shader, shm.irradiance(raw, n) / math.pi, rtol=1e-6, atol=1e-9)
    cube = ktx2.read_cube(bundle / "irradiance.ktx2").faces[..., :3]  # E/pi, stored as half
    np.testing.assert_allclose(cube, np.maximum(shader, 0), rtol=2e-3, atol=1e-4)
    # a uniform environment: sh[0] is its radiance, the rest vanish
    uniform = np.zeros((9, 3))
    uniform[0] = 2.0 * 4 * math.pi * 0.282095  # L00 of radiance 2 everywhere
    np.testing.assert_allclose(prescaled_sh(uniform)[0], 2.0, rtol=1e-5)


def test_brdf_lut_files(bundle):
    lut = specular.dfg_lut(64)
    exr = oiio.ImageBuf(str(bundle / "brdf_lut.exr")).get_pixels(oiio.FLOAT)
    np.testing.assert_allclose(exr[..., :2], lut, atol=1e-3)
    assert np.all(exr[..., 2] == 0)
    png = oiio.ImageBuf(str(bundle / "brdf_lut.png")).get_pixels(oiio.UINT8)
    np.testing.assert_array_equal(png[..., :2], np.round(lut * 255).astype(np.uint8))


def test_bake_errors_are_one_line(tmp_path, capsys):
    assert main(["bake", str(tmp_path / "none.hdr"), "-o", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err.strip()
    assert "none.hdr" in err and "\n" not in err
    (tmp_path / "file").write_text("x")
    assert main(["bake", str(PROBES / "uffizi.hdr"), "-o", str(tmp_path / "file"), *ARGS]) == 1
    assert "not a folder" in capsys.readouterr().err
    assert main(["bake", str(PROBES / "uffizi.hdr"), "-o", str(tmp_path / "o2"), "--samples", "0"]) == 1
    assert "samples" in capsys.readouterr().err


def test_threejs_orientation_bundle_reads_back_the_same_cubes(bundle, tmp_path):
    out = tmp_path / "three"
    assert main(["bake", str(PROBES / "uffizi.hdr"), "-o", str(out), "--orientation", "threejs", *ARGS]) == 0
    for name in ("skybox.ktx2", "specular.ktx2", "irradiance.ktx2"):
        a, b = ktx2.read_cube(bundle / name), ktx2.read_cube(out / name)
        for x, y in zip(a.levels, b.levels, strict=True):
            np.testing.assert_array_equal(x, y)
        raw = ktx2.read(out / name).levels[0]
        np.testing.assert_array_equal(raw, ktx2.mirror_x(ktx2.read(bundle / name).levels[0]))


def test_sh_json_coefficients_are_what_three_js_light_probes_expect(bundle):
    """three.js's shGetIrradianceAt (lights_pars_begin, r187) applied to sh.json's raw coefficients is
    the irradiance E(n) (three multiplies by albedo / pi itself): same order, axes and constants."""
    import json

    c = np.array(json.loads((bundle / "sh.json").read_text())["coefficients"])
    n = cubemap.face_directions(4).reshape(-1, 3)
    x, y, z = n[:, 0:1], n[:, 1:2], n[:, 2:3]
    three = (c[0] * 0.886227 + c[1] * 2.0 * 0.511664 * y + c[2] * 2.0 * 0.511664 * z + c[3] * 2.0 * 0.511664 * x
             + c[4] * 2.0 * 0.429043 * x * y + c[5] * 2.0 * 0.429043 * y * z + c[6] * (0.743125 * z * z - 0.247708)
             + c[7] * 2.0 * 0.429043 * x * z + c[8] * 0.429043 * (x * x - y * y))
    np.testing.assert_allclose(three, shm.irradiance(c, n), rtol=5e-5, atol=1e-6)  # three: 6-digit constants


def test_bake_target_filament_records_the_level_mapping(tmp_path):
    out = tmp_path / "fil"
    assert main(["bake", str(PROBES / "uffizi.hdr"), "-o", str(out), *ARGS, "--target", "filament"]) == 0
    kv = parse((out / "specular.ktx2").read_bytes())["kv"]
    import json

    info = json.loads(kv["nodeibl"].rstrip(b"\0").decode())
    want = [1 - math.sqrt(1 - p / 4) for p in range(5)]
    assert info["level_mapping"] == "filament"
    assert info["roughness"] == pytest.approx(want)
    assert [4 * r * (2 - r) for r in info["roughness"]] == pytest.approx(range(5))  # Filament's lod = level
    back = ktx2.read_cube(out / "specular.ktx2")
    assert back.roughness == pytest.approx(want) and back.meta["level_mapping"] == "filament"
    assert '"level_mapping": "filament"' in (out / "bake.json").read_text()


def test_bake_refuses_an_unknown_target(tmp_path, capsys):
    assert main(["bake", str(PROBES / "uffizi.hdr"), "-o", str(tmp_path / "x"), "--target", "unity"]) == 2
    assert "invalid choice: 'unity'" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
