"""RenderToFBO / MaterialShader: GL output against the numpy reference renderer, and invariants."""

from __future__ import annotations

import numpy as np
import pytest

from nodeibl.algo import material as mat
from nodeibl.algo import mesh as meshalgo
from nodeibl.algo import render_gl as rg
from nodeibl.algo import render_ref as rr
from nodeibl.algo import shapes
from nodeibl.algo.camera import OrbitCamera
from nodeibl.algo.cubemap import face_directions, sample_cube
from nodeibl.datatypes import Cube, Lights, Mesh, Object, decode, encode
from nodeibl.errors import InputError
from nodeibl.testing import run_node

SIZE = 64


def uv_sphere(center=(0.0, 0.0, 0.0), radius=1.0, rings=48) -> Mesh:
    """A UV sphere with outward counter-clockwise triangles (exact normals at the vertices)."""
    segs = 2 * rings
    th = np.linspace(0, np.pi, rings + 1)
    ph = np.linspace(0, 2 * np.pi, segs + 1)
    t, p = np.meshgrid(th, ph, indexing="ij")
    n = np.stack([np.sin(t) * np.sin(p), np.cos(t), np.sin(t) * np.cos(p)], -1).reshape(-1, 3)
    a = (np.arange(rings)[:, None] * (segs + 1) + np.arange(segs)[None, :]).reshape(-1)
    b = a + segs + 1
    idx = np.concatenate([np.stack([a, b, a + 1], 1), np.stack([a + 1, b, b + 1], 1)])
    return Mesh(np.asarray(center) + radius * n, n, np.zeros((len(n), 2)), idx)


def smooth_env(size=32, scale=1.0) -> Cube:
    """Smooth but direction-sensitive: a colour gradient plus a broad bright lobe (values above 1)."""
    d = face_directions(size)
    lobe = np.exp((d @ np.array([0.48, 0.6, 0.64]) - 1.0) / 0.15)[..., None]
    return Cube(((0.6 + 0.4 * d) * scale + 3.0 * lobe * np.array([1.0, 0.9, 0.7])).astype(np.float32))


def uniform_cube(value: float, size=8) -> Cube:
    return Cube(np.full((6, size, size, 3), value, np.float32))


ENV = smooth_env()
IRR = Cube(smooth_env(8, 0.5).faces * 0.5 + 0.2)  # stands in for a convolved map (smooth)
SPHERE = uv_sphere()
CAM = OrbitCamera(yaw=30.0, pitch=10.0, distance=3.0, fov=45.0)
PREFILTERED = Cube(ENV.faces, mips=(smooth_env(16).faces * 0.9, smooth_env(8).faces * 0.8),
                   roughness=(0.0, 0.5, 1.0))


def settings(**kw) -> rg.RenderSettings:
    base = dict(width=SIZE, height=SIZE, samples=0, format="rgba32f", camera=CAM)
    return rg.RenderSettings(**{**base, **kw})


def obj(shader: str, mesh: Mesh = SPHERE, **material) -> Object:
    return Object(mesh, shader, {**mat.DEFAULTS, **material}, specular=ENV, diffuse=IRR,
                  prefiltered=PREFILTERED)


def rel_rms(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((a - b) ** 2)) / np.mean(np.abs(b)))


# ------------------------------------------------------------------------------- GL vs reference

@pytest.mark.parametrize("shader", mat.SHADERS)
def test_gl_matches_reference(shader):
    o = obj(shader, roughness=0.4)
    lights = Lights([[0.3, 1.0, 0.5]], [[2.0, 1.8, 1.5]]) if shader == "lit" else None
    gl = rg.render_scene([o], ENV, lights, settings())
    ref = rr.render_reference([rr.Sphere((0, 0, 0), 1.0, o)], CAM, SIZE, SIZE, background=ENV, lights=lights)
    on = ref[..., 3] == 1
    assert on.sum() > 0.2 * SIZE * SIZE
    assert np.array_equal(gl[..., 3] == 1, on) or np.mean((gl[..., 3] == 1) != on) < 0.01
    assert rel_rms(gl[..., :3], ref[..., :3]) < 0.01
    assert rel_rms(gl[on][:, :3], ref[on][:, :3]) < 0.01


def test_reference_is_sensitive_to_the_shader():
    """The comparison above could not pass with a wrong shader: shaders differ far beyond the bound."""
    refs = {s: rr.render_reference([rr.Sphere((0, 0, 0), 1.0, obj(s))], CAM, SIZE, SIZE, background=ENV)
            for s in ("reflection", "refraction", "diffuse", "fresnel_diffuse")}
    names = list(refs)
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            assert rel_rms(refs[a][..., :3], refs[b][..., :3]) > 0.05, (a, b)


def test_reference_formulas():
    i = np.array([[0.0, -np.sqrt(0.5), -np.sqrt(0.5)]])
    n = np.array([[0.0, 1.0, 0.0]])
    assert np.allclose(mat.reflect(i, n), [[0.0, np.sqrt(0.5), -np.sqrt(0.5)]])
    t = mat.refract(i, n, 0.66)
    assert np.isclose(np.linalg.norm(t), 1.0)
    assert np.isclose(np.linalg.norm(t[0, [0, 2]]), 0.66 * np.sqrt(0.5))  # Snell: sin t = eta sin i
    tir = mat.refract(np.array([[0.0, -0.1, -np.sqrt(0.99)]]), n, 1.5)
    assert np.all(tir == 0)
    assert np.isclose(mat.empirical_fresnel(np.array(1.0), 0.9, 5.0), 0.1)  # head-on: bias
    assert np.isclose(mat.empirical_fresnel(np.array(0.0), 0.9, 5.0), 1.0)  # grazing: 1
    assert np.isclose(mat.dielectric_fresnel(np.array(1.0), 1 / 1.5), 0.04)
    assert np.allclose(mat.dielectric_fresnel(np.linspace(0, 1, 9), 1.0), 0.0)


def test_prefilter_level_selection_and_lut():
    assert mat.prefilter_levels((0.0, 0.5, 1.0), 3, 0.25) == (0, 1, 0.5)
    assert mat.prefilter_levels((0.0, 0.5, 1.0), 3, 1.0) == (1, 2, 1.0)
    assert mat.prefilter_levels((), 5, 0.5) == (1, 2, 1.0)
    assert mat.prefilter_levels((0.2, 0.6), 2, 0.1) == (0, 0, 0.0)
    lut = mat.brdf_lut()
    assert np.all(lut >= 0) and np.all(lut.sum(-1) <= 1.0 + 1e-6)
    assert lut[0, -1].sum() > 0.95  # smooth, head-on: the split sum keeps almost all energy
    assert lut[-1, 0].sum() < lut[0, -1].sum()


# ------------------------------------------------------------------------------- node graph invariants

def render_nodes(objects, background=None, lights=None, **params):
    defaults = dict(width=SIZE, height=SIZE, samples=0, format="rgba32f", yaw=CAM.yaw, pitch=CAM.pitch,
                    distance=CAM.distance, fov=CAM.fov)
    inputs = {"objects": objects}
    if background is not None:
        inputs["background"] = background
    if lights is not None:
        inputs["lights"] = lights
    out, ctx = run_node("RenderToFBO", inputs, **{**defaults, **params})
    return out["image"].pixels, ctx


def material_node(shader, specular=None, diffuse=None, mesh=SPHERE, **params):
    inputs = {"mesh": mesh}
    if specular is not None:
        inputs["specular"] = specular
    if diffuse is not None:
        inputs["diffuse"] = diffuse
    out, _ = run_node("MaterialShader", inputs, shader=shader, **params)
    return out["object"]


@pytest.mark.parametrize("shader", mat.SEED_SHADERS)
@pytest.mark.parametrize("fmt", ["rgba16f", "rgba32f"])
def test_uniform_environment_renders_its_radiance(shader, fmt):
    """Radiance L everywhere (irradiance of a uniform map = L in E/pi units): sphere and sky read L."""
    L = 2.5
    env = uniform_cube(L)
    o = material_node(shader, specular=env, diffuse=env)
    img, _ = render_nodes([o], env, format=fmt, samples=4)
    assert img[..., 3].max() == 1.0 and img[..., 3].min() == 0.0  # the sphere is there
    tol = 2e-3 if fmt == "rgba16f" else 1e-5
    assert np.allclose(img[..., :3], L, rtol=tol, atol=0)


def test_values_above_one_survive_the_fbo():
    env = uniform_cube(50.0)
    for fmt in ("rgba16f", "rgba32f"):
        img, _ = render_nodes([material_node("reflection", specular=env)], env, format=fmt)
        assert np.allclose(img[..., :3], 50.0, rtol=1e-3)


def test_refraction_with_eta_one_is_invisible():
    sky, _ = render_nodes([], ENV)
    o = material_node("refraction", specular=ENV, eta=1.0, fresnel="dielectric")
    img, _ = render_nodes([o], ENV)
    assert (img[..., 3] == 1).mean() > 0.2
    assert np.allclose(img[..., :3], sky[..., :3], rtol=2e-3, atol=1e-4)
    visible = material_node("refraction", specular=ENV, eta=0.66, fresnel="dielectric")
    assert not np.allclose(render_nodes([visible], ENV)[0][..., :3], sky[..., :3], rtol=0.05)


def test_chromatic_dispersion_with_equal_etas_equals_refraction():
    for mode in mat.FRESNEL_MODES:
        a = material_node("refraction", specular=ENV, eta=0.7, fresnel=mode)
        b = material_node("chromatic_dispersion", specular=ENV, eta_rgb=[0.7, 0.7, 0.7], fresnel=mode)
        ia, ib = render_nodes([a], ENV)[0], render_nodes([b], ENV)[0]
        assert np.allclose(ia, ib, rtol=1e-5, atol=1e-6)
    c = material_node("chromatic_dispersion", specular=ENV, fresnel="empirical")
    assert not np.allclose(render_nodes([c], ENV)[0], ia, rtol=1e-3)


def test_same_graph_renders_bit_identically():
    o = material_node("fresnel_diffuse", specular=ENV, diffuse=IRR)
    lights = Lights([[0.3, 1.0, 0.5], [-0.5, 0.5, 0.2]], [[2.0, 1.8, 1.5], [0.5, 0.5, 0.6]])
    a, _ = render_nodes([o], ENV, lights, samples=4, ground=True, format="rgba16f")
    b, _ = render_nodes([o], ENV, lights, samples=4, ground=True, format="rgba16f")
    assert np.array_equal(a, b)


def test_background_only_matches_the_project_sampler():
    img, _ = render_nodes([], ENV, width=48, height=32)
    dirs = CAM.ray_directions(48, 32)
    assert np.allclose(img[..., :3], sample_cube(ENV.faces, dirs), rtol=1e-4, atol=1e-5)
    assert np.all(img[..., 3] == 0)
    empty, _ = render_nodes([])
    assert np.all(empty == 0)


def _pixel_of(point: np.ndarray, cam: OrbitCamera, size: int) -> tuple[int, int]:
    clip = cam.projection(1.0, 0.1, 10.0) @ cam.view() @ np.append(point, 1.0)
    ndc = clip[:2] / clip[3]
    return int((1 - ndc[1]) / 2 * size), int((ndc[0] + 1) / 2 * size)


def test_orbiting_the_camera_keeps_the_diffuse_colour_of_a_surface_point():
    """World-space normals: the seed's view-space lookup (its equation 4) would turn the lighting."""
    size = 96
    o = material_node("diffuse", diffuse=ENV)
    point = np.array([np.sin(np.radians(20)), 0.0, np.cos(np.radians(20))])  # seen by both cameras
    colours = []
    for yaw in (-10.0, 50.0):
        cam = OrbitCamera(yaw=yaw, pitch=0.0, distance=3.0, fov=45.0)
        img, _ = render_nodes([o], None, width=size, height=size, yaw=yaw, pitch=0.0)
        r, c = _pixel_of(point, cam, size)
        colours.append(img[r, c, :3])
    expected = sample_cube(ENV.faces, point[None])[0]
    assert np.allclose(colours[0], colours[1], rtol=0.03)
    assert np.allclose(colours[0], expected, rtol=0.03)


def test_msaa_gives_fractional_coverage():
    o = material_node("reflection", specular=ENV)
    img, ctx = render_nodes([o], ENV, samples=4)
    a = img[..., 3]
    assert ((a > 0.1) & (a < 0.9)).sum() > 20
    assert ctx.stats["samples"] == 4
    img8, ctx8 = render_nodes([o], ENV, samples=8)  # llvmpipe caps at 4: a warning, not a failure
    assert ctx8.stats["samples"] <= 8 and (ctx8.stats["samples"] == 8 or ctx8.messages)


def test_several_objects_and_occlusion():
    near = material_node("reflection", specular=uniform_cube(1.0), mesh=uv_sphere((0, 0, 1.2), 0.4, 24))
    far = material_node("reflection", specular=uniform_cube(3.0), mesh=uv_sphere((0, 0, 0), 1.0, 24))
    img, ctx = render_nodes([far, near], None, yaw=0.0, pitch=0.0)
    assert ctx.stats["objects"] == 2
    assert np.allclose(img[SIZE // 2, SIZE // 2, :3], 1.0)  # the near sphere hides the far one
    assert np.allclose(img[SIZE // 2, SIZE // 2 - 20, :3], 3.0)


# ------------------------------------------------------------------------------- lights and shadows

ABOVE = uv_sphere((0.0, 1.0, 0.0), 1.0, 32)
SHADOW_CAM = OrbitCamera(yaw=20.0, pitch=35.0, distance=7.0, fov=45.0, target=(0.0, 0.5, 0.0))


def test_single_light_shadow_on_ground_matches_ray_traced_shadow():
    lights = Lights([[0.9, 1.0, -0.4]], [[3.0, 3.0, 3.0]])
    o = material_node("diffuse", diffuse=IRR, mesh=ABOVE)
    s = settings(camera=SHADOW_CAM, ground=True, shadow_size=512)
    gl = rg.render_scene([o], ENV, lights, s)
    ref = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, o)], SHADOW_CAM, SIZE, SIZE, background=ENV,
                              lights=lights, ground=True)
    bare = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, o)], SHADOW_CAM, SIZE, SIZE)
    on_sphere = bare[..., 3] == 1  # a one-light shadow is opaque too: tell it from the sphere
    ground = ~on_sphere
    shadow = ground & (ref[..., 3] > 0.99)
    lit_ground = ground & (ref[..., 3] < 0.01)
    assert shadow.sum() > 30 and lit_ground.sum() > 1000
    # the ground darkens below the sphere (one light: black, opaque shadow) and nowhere else
    assert np.mean(gl[shadow][:, 3] > 0.9) > 0.9
    assert np.max(gl[lit_ground][:, 3]) < 0.05 or np.mean(gl[lit_ground][:, 3] < 0.01) > 0.99
    sky = rg.render_scene([], ENV, None, s)
    same = np.all(np.isclose(gl[..., :3], sky[..., :3], rtol=1e-3, atol=1e-4), axis=-1)
    assert np.mean(same[lit_ground]) > 0.99  # misses: shadow-map texels along the shadow's edge
    assert np.mean(gl[shadow][:, :3].mean(-1) < 0.1 * sky[shadow][:, :3].mean(-1)) > 0.9
    assert np.sqrt(np.mean((gl[..., 3] - ref[..., 3]) ** 2)) < 0.1
    # the object's own diffuse shading with the shadowed split against the reference
    assert rel_rms(gl[on_sphere][:, :3], ref[on_sphere][:, :3]) < 0.03


def test_shadowed_lights_are_not_counted_twice():
    """On a convex object nothing is occluded: shading with the split equals shading without lights."""
    lights = Lights([[0.3, 1.0, 0.5], [-1.0, 0.2, 0.3]], [[1.0, 1.0, 1.0], [0.5, 0.4, 0.3]])
    o = material_node("diffuse", diffuse=uniform_cube(1.0), mesh=uv_sphere(rings=32))
    plain, _ = render_nodes([o], None)
    split, ctx = render_nodes([o], None, lights, shadow_size=1024)
    assert ctx.stats["shadowed_lights"] == 2
    on = plain[..., 3] == 1
    err = np.abs(split[on][:, :3] - plain[on][:, :3])
    assert np.mean(err < 0.02) > 0.97  # the few misses are shadow-map acne at the terminator
    # without shadow maps (K = 0) the lights are part of the ambient: exactly the plain render
    none, _ = render_nodes([o], None, lights, shadow_lights=0)
    assert np.allclose(none, plain, atol=1e-6)


def test_lit_shader_and_strongest_lights_get_shadows():
    lights = Lights([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 1.0]], [[0.1, 0.1, 0.1], [5, 5, 5], [1, 1, 1]])
    o = material_node("lit", mesh=ABOVE, roughness=0.5)
    img, ctx = render_nodes([o], ENV, lights, ground=True, shadow_lights=1, yaw=SHADOW_CAM.yaw,
                            pitch=SHADOW_CAM.pitch, distance=SHADOW_CAM.distance,
                            target=list(SHADOW_CAM.target))
    assert ctx.stats == {**ctx.stats, "shadowed_lights": 1, "lights": 3}
    ref = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, o)], SHADOW_CAM, SIZE, SIZE, background=ENV,
                              lights=lights, ground=True, shadow_lights=1)
    assert np.sqrt(np.mean((img[..., 3] - ref[..., 3]) ** 2)) < 0.1
    on = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, o)], SHADOW_CAM, SIZE, SIZE)[..., 3] == 1
    assert rel_rms(img[on][:, :3], ref[on][:, :3]) < 0.03


# ------------------------------------------------------------------------------- bad input and checks

def test_bad_input_gives_clear_errors():
    empty = Mesh(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 3)))
    with pytest.raises(InputError, match="empty"):
        material_node("reflection", specular=ENV, mesh=empty)
    pos = SPHERE.positions.copy()
    pos[5] = np.nan
    nan_mesh = Mesh(pos, SPHERE.normals, SPHERE.uvs, SPHERE.indices)
    with pytest.raises(InputError, match="NaN"):
        material_node("reflection", specular=ENV, mesh=nan_mesh)
    with pytest.raises(InputError, match="specular"):
        material_node("refraction", diffuse=IRR)
    with pytest.raises(InputError, match="diffuse"):
        material_node("fresnel_diffuse", specular=ENV)
    bad = Object(SPHERE, "diffuse", {})
    with pytest.raises(InputError, match=r"objects\[0\].*diffuse"):
        rg.render_scene([bad], None, None, settings())
    with pytest.raises(InputError, match="samples"):
        render_nodes([], None, samples=3)


def test_check_reports_missing_maps_per_shader():
    from nodeibl.registry import get

    node = get("MaterialShader")()
    assert node.check({"shader": "reflection"}, {"mesh", "specular"}) == []
    assert any("specular" in p for p in node.check({"shader": "reflection"}, {"mesh"}))
    assert any("diffuse" in p for p in node.check({"shader": "reflect_diffuse"}, {"mesh", "specular"}))
    assert node.check({"shader": "diffuse"}, {"mesh", "diffuse"}) == []
    assert any("prefiltered" in p for p in node.check({"shader": "pbr"}, {"mesh", "diffuse"}))
    assert node.check({"shader": "lit"}, {"mesh"}) == []
    render = get("RenderToFBO")()
    assert render.check({"samples": 3}, set()) and not render.check({"samples": 4}, set())


def test_object_round_trips_through_serialisation():
    o = material_node("pbr", specular=ENV, diffuse=IRR, roughness=0.7)
    arrays: dict = {}
    back = decode(encode(o, arrays), arrays)
    assert isinstance(back, Object) and back.shader == "pbr" and back.material["roughness"] == 0.7
    assert np.array_equal(back.mesh.positions, o.mesh.positions)
    assert np.array_equal(back.specular.faces, ENV.faces) and back.prefiltered is None


def test_camera_conventions():
    cam = OrbitCamera()
    assert np.allclose(cam.eye, [0, 0, 3])
    d = cam.ray_directions(3, 3)
    assert np.allclose(d[1, 1], [0, 0, -1])  # centre pixel looks down -Z
    assert d[0, 1, 1] > 0 and d[1, 2, 0] > 0  # row 0 at the top, columns grow toward +X
    assert np.allclose(OrbitCamera(yaw=90).eye, [3, 0, 0])
    assert OrbitCamera(pitch=30).eye[1] > 0
    with pytest.raises(ValueError, match="distance"):
        OrbitCamera(distance=0)


def test_oversized_shadow_atlas_is_refused_cleanly():
    lights = Lights(np.tile([[0.0, 1.0, 0.0]], (256, 1)), np.ones((256, 3)))
    o = material_node("diffuse", diffuse=IRR)
    # through the engine (run_node) the node's peak estimate refuses it before the GL atlas limit does
    with pytest.raises(InputError, match="shadow atlas|at its peak"):
        render_nodes([o], None, lights, shadow_lights=256, shadow_size=4096)
    img, _ = render_nodes([o], None, lights, shadow_lights=4, shadow_size=64)  # the context still works
    assert img[..., 3].max() == 1.0


def test_closed_meshes_skip_back_faces_without_changing_the_image():
    cube = Mesh(np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float), np.zeros((8, 3)),
                np.zeros((8, 2)), np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                                            [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]]))
    assert rg.closed_outward(cube.positions, cube.indices)
    assert not rg.closed_outward(cube.positions, cube.indices[:, ::-1])  # inward faces
    assert not rg.closed_outward(cube.positions, cube.indices[1:])  # a hole
    assert not rg.closed_outward(SPHERE.positions, SPHERE.indices)  # poles: degenerate triangles, drawn whole
    ico = shapes.make("sphere", 32)
    assert rg.closed_outward(ico.positions, ico.indices)
    o = obj("lit", mesh=ico)
    lights = Lights([[0.3, 1.0, 0.5], [-0.6, 0.4, 0.2]], [[2.0, 1.8, 1.5], [0.6, 0.6, 0.7]])
    s = settings(ground=True, samples=4, format="rgba16f")
    culled = rg.render_scene([o], ENV, lights, s)
    full = rg.SceneRenderer([o], ENV, lights, s)
    try:
        full._closed = [False]
        whole = full.render()
    finally:
        full.release()
    differ = np.any(np.abs(culled - whole) > 1e-3, axis=-1)
    assert differ.mean() < 0.005  # at most a silhouette sample where a back face tied the front one


def test_many_shadowed_lights_on_the_ground_match_ray_traced_shadows():
    """The ground's cells loop only over the lights whose shadow can reach them; the rest add up as lit."""
    rng = np.random.default_rng(3)
    d = rng.normal(size=(12, 3))
    d[:, 1] = np.abs(d[:, 1]) + 0.3
    lights = Lights(d / np.linalg.norm(d, axis=1, keepdims=True), rng.uniform(0.2, 1.0, (12, 3)))
    o = material_node("diffuse", diffuse=IRR, mesh=ABOVE)
    gl = rg.render_scene([o], ENV, lights, settings(camera=SHADOW_CAM, ground=True, shadow_lights=12,
                                                    shadow_size=256))
    ref = rr.render_reference([rr.Sphere((0, 1, 0), 1.0, o)], SHADOW_CAM, SIZE, SIZE, background=ENV,
                              lights=lights, ground=True, shadow_lights=12)
    assert ref[..., 3].max() > 0.2  # there are shadows
    assert np.sqrt(np.mean((gl[..., 3] - ref[..., 3]) ** 2)) < 0.05


# ------------------------------------------------------------------------------- back faces only through openings

def test_opening_caps_of_open_and_closed_meshes():
    cube = shapes.make("cube", 1)
    assert rg.opening_caps(cube.positions, cube.indices) is None  # closed: nothing to cap
    tris = cube.indices.reshape(-1, 3)
    keep = np.ones(len(tris), bool)
    top = np.all(cube.positions[tris][:, :, 1] > cube.positions[:, 1].max() - 1e-5, axis=1)
    keep[top] = False  # an open box: the top face removed
    caps = rg.opening_caps(cube.positions, tris[keep].reshape(-1))
    assert caps is not None and len(caps) == 1
    rim = caps[0]
    assert np.allclose(rim[:-1, 1], cube.positions[:, 1].max()) and np.allclose(rim[-1], rim[:-1].mean(axis=0))
    flipped = tris[keep].copy()
    flipped[0] = flipped[0, ::-1]  # one face wound the other way: no safe caps
    assert rg.opening_caps(cube.positions, flipped.reshape(-1)) is None
    teapot = shapes.make("teapot", 6)
    assert len(rg.opening_caps(teapot.positions, teapot.indices)) == 6  # rims of body and lid, spout, handle


@pytest.mark.parametrize("samples", [0, 4])
def test_back_faces_drawn_only_through_openings_change_nothing(samples):
    teapot = meshalgo.fit_unit_sphere(shapes.make("teapot", 8))
    env = smooth_env(16)
    obj = Object(teapot, "refraction", {}, specular=env)
    for yaw, pitch in ((30.0, 20.0), (200.0, 60.0), (100.0, -30.0)):
        st = rg.RenderSettings(96, 96, samples, "rgba32f", OrbitCamera(yaw, pitch, 3.0, 45.0))
        r = rg.SceneRenderer([obj], env, None, st)
        try:
            assert r._caps[0] is not None
            scissored = r.render()
            r._caps = [None]  # every back face, everywhere
            full = r.render()
        finally:
            r.release()
        diff = np.abs(scissored - full).max(axis=-1)
        assert np.mean(diff > 0) < 1e-3  # only samples where a back face ties the front one at a silhouette
