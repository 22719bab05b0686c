"""The GL renderer's split (issue 11): SceneRenderer owns its GL objects through a context manager."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import mesh_topology, primitives, render_resources
from nodeibl.algo import render_gl as rg
from nodeibl.datatypes import Cube, Lights, Object
from nodeibl.errors import InputError


def _scene():
    m = primitives.sphere(8)
    cube = Cube(np.full((6, 4, 4, 3), 0.5, np.float32))
    lights = Lights(np.array([[0.0, 1.0, 0.0]]), np.array([[1.0, 1.0, 1.0]]))
    return [Object(mesh=m, shader="reflection", material={}, specular=cube)], cube, lights


def test_context_manager_renders_and_releases_every_gl_object():
    objects, cube, lights = _scene()
    s = rg.RenderSettings(width=16, height=12, samples=0, ground=True)
    with rg.SceneRenderer(objects, cube, lights, s) as r:
        owned = list(r._objects)
        assert not any(type(res.mglo).__name__ == "InvalidObject" for res in owned)
        img = r.render()
        assert len(owned) > 5
    assert img.shape == (12, 16, 4)
    assert np.allclose(img[6, 8, :3], 0.5, atol=2e-3)  # a mirror in a uniform world shows that world
    assert all(type(res.mglo).__name__ == "InvalidObject" for res in owned)
    assert r.live == 0 and r._cubes == {} and r._meshes == {}
    r.release()  # twice is harmless
    assert np.array_equal(rg.render_scene(objects, cube, lights, s), img)


def test_refused_scene_releases_what_it_made(monkeypatch):
    objects, cube, lights = _scene()
    made = []
    keep = render_resources.GLResources._keep
    monkeypatch.setattr(render_resources.GLResources, "_keep", lambda self, res: made.append(res) or keep(self, res))
    with pytest.raises(InputError, match="shadow atlas"):
        rg.SceneRenderer(objects, cube, lights, rg.RenderSettings(shadow_lights=1, shadow_size=1 << 20))
    assert made, "the background cube was uploaded before the refusal"
    assert all(type(res.mglo).__name__ == "InvalidObject" for res in made)  # moderngl marks released ones


def test_names_stay_importable_from_render_gl():
    for name in ("closed_outward", "watertight", "opening_caps", "components"):
        assert getattr(rg, name) is getattr(mesh_topology, name)
    assert rg.RenderSettings is render_resources.RenderSettings
    assert rg.GROUND_EXTENT == 20.0 and rg.MAX_LIGHTS == 1024 and rg.MAX_SHADOWED == 256


@pytest.mark.parametrize("module", ["render_gl", "render_resources", "render_shadows", "mesh_topology"])
def test_render_modules_stay_small(module):
    import importlib
    import inspect

    src = inspect.getsource(importlib.import_module(f"nodeibl.algo.{module}"))
    assert len(src.splitlines()) <= 600


def test_gl_brdf_lut_is_the_numpy_table():
    """The renderer's split-sum table comes from the GPU pass: within 5e-5 of `material.brdf_lut` (the
    numpy reference renderer's), never above 1 in albedo, computed once and read-only."""
    from nodeibl.algo import material as mat

    got = render_resources.gl_brdf_lut()
    want = mat.brdf_lut()
    assert got.shape == want.shape == (64, 64, 2) and got.dtype == np.float32
    assert float(np.abs(got - want).max()) < 5e-5
    assert float(got.sum(axis=-1).max()) <= 1 + 1e-6
    assert render_resources.gl_brdf_lut() is got and not got.flags.writeable
