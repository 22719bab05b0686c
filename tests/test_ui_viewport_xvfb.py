"""Smoke test of the real GL viewport: start Xvfb, run `nodeibl gui GRAPH --screenshot` on the xcb
platform and check that the viewer region of the PNG shows the evaluated image, drawn by OpenGL.

Xvfb is a CI requirement (.ci/run installs it): without it this test fails, it does not skip."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from nodeibl.ui.preview import to_srgb8

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def display():
    xvfb = shutil.which("Xvfb")
    assert xvfb, "Xvfb is not installed (apt-get install xvfb; .ci/run installs it)"
    for n in range(91, 140):
        if not Path(f"/tmp/.X11-unix/X{n}").exists() and not Path(f"/tmp/.X{n}-lock").exists():
            break
    proc = subprocess.Popen([xvfb, f":{n}", "-screen", "0", "1600x1000x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t0 = time.perf_counter()
    while not Path(f"/tmp/.X11-unix/X{n}").exists():
        assert proc.poll() is None, "Xvfb exited at start"
        assert time.perf_counter() - t0 < 10, "Xvfb did not start in 10 s"
        time.sleep(0.05)
    yield f":{n}"
    proc.terminate()
    proc.wait(5)


def screenshot(display: str, graph: Path, tmp_path: Path) -> tuple[np.ndarray, dict, str]:
    png, info = tmp_path / f"{graph.stem}.png", tmp_path / f"{graph.stem}.json"
    env = dict(os.environ, DISPLAY=display, QT_QPA_PLATFORM="xcb", NODEIBL_SCREENSHOT_INFO=str(info),
               NODEIBL_APP_DIR=str(tmp_path / "app"))
    env.pop("NODEIBL_NO_GL_VIEWPORT", None)
    run = subprocess.run([sys.executable, "-m", "nodeibl", "gui", str(graph), "--screenshot", str(png)],
                         env=env, capture_output=True, text=True, timeout=50, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    return iio.imread(png)[..., :3], json.loads(info.read_text()), run.stderr


def write_graph(path: Path, nodes: list[dict], edges: list[dict], output: str) -> Path:
    path.write_text(json.dumps({"format": "nodeibl-graph", "version": 1, "nodes": nodes, "edges": edges,
                                "output": output}))
    return path


def viewer(img: np.ndarray, info: dict) -> np.ndarray:
    x, y, w, h = info["viewport"]
    return img[y:y + h, x:x + w].astype(float)


def test_gl_viewport_shows_the_probe(display, tmp_path):
    probe = REPO / "graphs" / "probes" / "uffizi.hdr"
    graph = write_graph(tmp_path / "probe.json", [{"id": "load", "type": "HDRLoad", "params": {"path": str(probe)}}],
                        [], "load")
    img, info, stderr = screenshot(display, graph, tmp_path)
    assert info["renderer"].startswith("OpenGL"), info
    assert info["finished"] and info["viewed"] == "load"
    region = viewer(img, info)
    h, w = region.shape[:2]
    centre = region[h // 4: 3 * h // 4, w // 4: 3 * w // 4]
    assert centre.std() > 20, "viewer region is flat: the probe is not shown"
    assert 30 < centre.mean() < 240, f"viewer region mean {centre.mean():.1f}: blank or black"


def test_gl_viewport_pixels_match_the_display_transform(display, tmp_path):
    color = [0.8, 0.3, 0.05]
    graph = write_graph(tmp_path / "flat.json",
                        [{"id": "c", "type": "Constant", "params": {"color": color, "width": 64, "height": 32}}],
                        [], "c")
    img, info, _ = screenshot(display, graph, tmp_path)
    region = viewer(img, info)
    h, w = region.shape[:2]
    patch = region[h // 2 - 3: h // 2 + 3, w // 2 - 3: w // 2 + 3].reshape(-1, 3)
    expect = to_srgb8(np.array(color, np.float32)).astype(float)
    assert np.abs(patch - expect).max() <= 2, (patch[0], expect)
