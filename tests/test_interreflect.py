"""Interreflection: the cube capture against numpy (background lookup, ray-cast coverage) and the switch."""

from __future__ import annotations

import numpy as np

from nodeibl.algo import cubemap as cm
from nodeibl.algo import interreflect as ir
from nodeibl.algo import material as mat
from nodeibl.algo import render_ref as rr
from nodeibl.datatypes import Cube, Object
from nodeibl.testing import run_node
from tests.test_render import ENV, uv_sphere


def _obj(shader: str, center, radius, **material) -> Object:
    return Object(uv_sphere(center, radius, rings=32), shader, {**mat.DEFAULTS, **material}, specular=ENV,
                  diffuse=Cube(np.full((6, 4, 4, 3), 2.0, np.float32)))


def test_capture_of_the_background_is_the_cube_itself():
    faces = ir.capture_cube([], ENV, None, np.zeros(3), 32, "rgba32f")
    ref = cm.sample_cube(ENV.faces, cm.face_directions(32, np.float32))
    assert np.abs(faces[..., :3] - ref).max() < 1e-5 * ref.max()  # the face orientation is GL's
    assert np.all(faces[..., 3] == 0)


def test_capture_sees_the_other_objects_where_a_ray_cast_does():
    others = [_obj("diffuse", (1.5, 0.3, 0.0), 0.6, albedo=[0.8] * 3),
              _obj("diffuse", (0.0, -0.2, -2.0), 0.8, albedo=[0.8] * 3)]
    centre = np.array([0.0, 0.0, 0.5])
    faces = ir.capture_cube(others, ENV, None, centre, 48, "rgba32f")
    d = cm.face_directions(48)
    t, _ = rr._hit_spheres(np.broadcast_to(centre, d.shape), d, [rr.Sphere((1.5, 0.3, 0.0), 0.6, others[0]),
                                                                   rr.Sphere((0.0, -0.2, -2.0), 0.8, others[1])])
    hit = np.isfinite(t)
    got = faces[..., 3] > 0.5
    assert hit.sum() > 300
    assert (got != hit).mean() < 0.01  # silhouette pixels only
    # where a sphere is seen, it is shaded: diffuse albedo 0.8 * irradiance 2 (E/pi units) = 1.6 grey
    assert np.allclose(faces[hit & got][..., :3], 1.6, rtol=0.02)


def test_switch_makes_a_mirror_reflect_its_neighbour():
    mirror = _obj("reflection", (-0.7, 0.0, 0.0), 0.6)
    dark = Object(uv_sphere((0.7, 0.0, 0.0), 0.6, rings=32), "diffuse", {**mat.DEFAULTS, "albedo": [0.0, 0.0, 0.0]},
                  diffuse=ENV)
    common = dict(width=64, height=48, samples=0, format="rgba32f", yaw=0.0, pitch=0.0, distance=3.0)
    off, _ = run_node("RenderToFBO", {"objects": [mirror, dark], "background": ENV}, **common)
    on, ctx = run_node("RenderToFBO", {"objects": [mirror, dark], "background": ENV}, interreflection=True,
                       interreflection_size=64, **common)
    assert ctx.stats["interreflection_cubes"] == 1  # the diffuse sphere reads no environment
    a, b = off["image"].pixels, on["image"].pixels
    # the mirror's right edge faces the black sphere: it turns dark; the black sphere is unchanged
    band = (slice(22, 27), slice(24, 28))
    assert b[band][..., :3].mean() < 0.1 * a[band][..., :3].mean()
    assert np.allclose(a[:, :20], b[:, :20], rtol=0.03, atol=0.01)  # far side: the environment, resampled
    assert np.array_equal(a[:, 40:], b[:, 40:])


def test_one_object_is_unchanged():
    objs = [_obj("reflection", (0.0, 0.0, 0.0), 1.0)]
    out, captured = ir.with_interreflections(objs, ENV, None, 16)
    assert captured == 0 and out[0] is objs[0]
