"""GL renderer of RenderToFBO and the GUI viewport: objects lit by cubes, skybox, shadow-catching ground.

`SceneRenderer` uploads a scene once (meshes, cubes, lights, shadow atlas) and then renders any
camera into a float framebuffer (MSAA resolved), so the viewport can orbit without re-uploading;
`render_scene` is the one-shot form used by the node. Shading follows `material.py` exactly; the
numpy reference in `render_ref.py` is its test oracle.

Shadows: the K strongest lights get a depth tile each in one square atlas, rendered with an
orthographic projection fitted to the objects' bounding sphere; receivers outside a tile are lit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import moderngl
import numpy as np

from .. import gl
from ..datatypes import Cube, Lights, Object
from ..errors import InputError
from . import material as mat
from .camera import OrbitCamera, gl_bytes, look_at, orthographic

FORMATS = {"rgba16f": "f2", "rgba32f": "f4"}
GROUND_EXTENT = 20.0  # ground half size in scene radii (render_ref uses the same)
_SHADER_DEFINE = {s: "SHADER_" + s.upper() for s in mat.SHADERS}
MAX_LIGHTS = 1024  # lights.glsl: the per-pixel loops of `lit` (beyond it only ambients see them)
MAX_SHADOWED = 256  # lights.glsl: lights with a shadow-map tile


@dataclass(frozen=True)
class RenderSettings:
    width: int = 256
    height: int = 256
    samples: int = 4
    format: str = "rgba16f"
    camera: OrbitCamera = field(default_factory=OrbitCamera)
    ground: bool = False
    shadow_lights: int = 16
    shadow_size: int = 256
    shadow_bias: float = 0.002  # light-space depth (fraction of the scene's diameter along the light)


def scene_bounds(objects: list[Object]) -> tuple[np.ndarray, np.ndarray]:
    """(min corner, max corner) of every object's mesh; a unit box around the origin without objects."""
    if not objects:
        return -np.ones(3), np.ones(3)
    b = np.array([o.mesh.bounds for o in objects], np.float64)
    return b[:, 0].min(axis=0), b[:, 1].max(axis=0)


def validate_object(obj: Object, where: str) -> None:
    """Refuse what would crash or poison the GL draw, with a message naming the input."""
    m = obj.mesh
    if len(m.indices) == 0 or len(m.positions) == 0:
        raise InputError(f"{where}: mesh is empty (no triangles)")
    if not np.all(np.isfinite(m.positions)) or not np.all(np.isfinite(m.normals)):
        raise InputError(f"{where}: mesh has NaN or infinite vertex positions or normals")
    if obj.shader not in mat.SHADERS:
        raise InputError(f"{where}: unknown shader '{obj.shader}' (one of {', '.join(mat.SHADERS)})")
    for name in mat.NEEDS[obj.shader]:
        if getattr(obj, name) is None:
            raise InputError(f"{where}: shader '{obj.shader}' needs the '{name}' cube")
    if obj.shader == "pbr" and obj.prefiltered is None and obj.specular is None:
        raise InputError(f"{where}: shader 'pbr' needs a 'prefiltered' (or 'specular') cube")


class SceneRenderer:
    """GPU resources for one scene; `render(camera)` may be called many times. Call `release()`."""

    def __init__(self, objects: list[Object], background: Cube | None, lights: Lights | None,
                 settings: RenderSettings) -> None:
        for k, o in enumerate(objects):
            validate_object(o, f"objects[{k}]")
        if settings.format not in FORMATS:
            raise InputError(f"format must be one of {', '.join(FORMATS)}, got '{settings.format}'")
        self.ctx = gl.gl_context()
        self.settings = settings
        self.objects = objects
        self._owned: list = []
        self._cubes: dict[int, moderngl.TextureCube] = {}
        self._meshes: dict[int, tuple[moderngl.Buffer, moderngl.Buffer]] = {}
        self.max_samples = int(self.ctx.max_samples)
        self.samples = min(settings.samples, self.max_samples) if settings.samples > 1 else 0
        self.bmin, self.bmax = scene_bounds(objects)
        self.center = (self.bmin + self.bmax) / 2
        self.radius = max(float(np.linalg.norm(self.bmax - self.bmin)) / 2, 1e-6)
        try:
            self.background = self._cube(background.faces) if background is not None else None
            self._dummy_cube = self._cube(np.zeros((6, 1, 1, 3), np.float32))
            self._lut = None
            self._setup_lights(objects, lights)
            self._setup_targets()
            self._draws = [self._setup_object(o) for o in objects]
            depth_prog = gl.program("shadow_depth.vert", "shadow_depth.frag")
            self._depth_vaos = [self._keep(self.ctx.vertex_array(depth_prog, [(vbo, "3f 12x", "in_position")],
                                                                 ibo))
                                for vbo, ibo in (self._mesh(o) for o in objects)]
            self._setup_ground()
        except BaseException:
            self.release()  # a refused scene must not leak GL objects into the thread's context
            raise

    # ------------------------------------------------------------------ resources
    def _keep(self, res):
        self._owned.append(res)
        return res

    def _cube(self, faces: np.ndarray) -> moderngl.TextureCube:
        key = id(faces)
        if key not in self._cubes:
            f = np.ascontiguousarray(faces[..., :3] if faces.shape[3] >= 3 else
                                     np.repeat(faces[..., :1], 3, axis=3), np.float32)
            n = f.shape[1]
            tex = self._keep(self.ctx.texture_cube((n, n), 3, dtype="f4"))
            for i in range(6):
                tex.write(i, f[i].tobytes())
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            self._cubes[key] = tex
        return self._cubes[key]

    def _mesh(self, obj: Object) -> tuple[moderngl.Buffer, moderngl.Buffer]:
        key = id(obj.mesh)
        if key not in self._meshes:
            m = obj.mesh
            vbo = self._keep(self.ctx.buffer(np.hstack([m.positions, m.normals]).astype(np.float32).tobytes()))
            ibo = self._keep(self.ctx.buffer(m.indices.astype(np.uint32).tobytes()))
            self._meshes[key] = (vbo, ibo)
        return self._meshes[key]

    def _brdf_lut(self) -> moderngl.Texture:
        if self._lut is None:
            lut = mat.brdf_lut()
            self._lut = self._keep(self.ctx.texture(lut.shape[1::-1], 2, lut.tobytes(), dtype="f4"))
            self._lut.repeat_x = self._lut.repeat_y = False
        return self._lut

    def _setup_lights(self, objects: list[Object], lights: Lights | None) -> None:
        """Shadow order, tiles and light matrices; the atlas is rendered once (it does not depend on the camera)."""
        s = self.settings
        self.light_dirs = np.zeros((0, 3))
        self.light_colors = np.zeros((0, 3))
        self.num_shadowed = 0
        if lights is not None and len(lights):
            order = mat.shadow_order(lights.colors)
            d = lights.directions[order]
            self.light_dirs = d / np.linalg.norm(d, axis=-1, keepdims=True)
            self.light_colors = lights.colors[order]
            self.num_shadowed = min(s.shadow_lights, len(order), MAX_SHADOWED) if objects else 0
        k = self.num_shadowed
        grid = max(1, math.ceil(math.sqrt(k)))
        atlas = grid * s.shadow_size if k else 1
        limit = int(self.ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
        if atlas > limit:
            raise InputError(f"shadow atlas {atlas}^2 exceeds the GL limit {limit}: lower shadow_size or "
                             "shadow_lights")
        self.atlas = self._keep(self.ctx.depth_texture((atlas, atlas)))
        self.atlas.compare_func = "<="
        self.atlas.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.atlas.repeat_x = self.atlas.repeat_y = False
        n = len(self.light_dirs)
        self.dropped_lights = max(0, n - MAX_LIGHTS)
        colors = np.zeros((MAX_LIGHTS, 4), np.float32)
        dirs = np.zeros((MAX_LIGHTS, 4), np.float32)
        dirs[:min(n, MAX_LIGHTS), :3] = self.light_dirs[:MAX_LIGHTS]
        colors[:min(n, MAX_LIGHTS), :3] = self.light_colors[:MAX_LIGHTS]
        shadows = np.zeros((MAX_SHADOWED, 4, 4), np.float32)
        tiles = np.zeros((MAX_SHADOWED, 4), np.float32)
        to_unit = np.array([[0.5, 0, 0, 0.5], [0, 0.5, 0, 0.5], [0, 0, 0.5, 0.5], [0, 0, 0, 1.0]])
        self.light_vp: list[np.ndarray] = []
        self.tiles: list[tuple[int, int]] = []
        r = self.radius * 1.02
        for i in range(k):
            view = look_at(self.center + self.light_dirs[i] * 2 * r, self.center)
            vp = orthographic(r, r, r, 3 * r) @ view
            self.light_vp.append(vp)
            tx, ty = i % grid, i // grid
            self.tiles.append((tx * s.shadow_size, ty * s.shadow_size))
            shadows[i] = (to_unit @ vp).T  # column-major for GLSL
            tiles[i] = [tx / grid, ty / grid, 1 / grid, 1 / grid]
        self.light_ubo = self._keep(self.ctx.buffer(np.concatenate([dirs, colors]).tobytes()))
        self.shadow_ubo = self._keep(self.ctx.buffer(shadows.tobytes() + tiles.tobytes()))
        # the ground's normal is +Y everywhere: its unshadowed lights sum to one constant (all of them)
        up = np.maximum(self.light_dirs[k:, 1], 0.0) if n > k else np.zeros(0)
        self.ground_rest = tuple(float(v) for v in (up @ self.light_colors[k:] / math.pi if n > k
                                                     else np.zeros(3)))
        self.shadow_normal_offset = 1.5 * (2 * r / s.shadow_size)
        self.tile_margin = 0.5 / s.shadow_size
        self._shadow_pass_done = False

    def _setup_targets(self) -> None:
        s = self.settings
        dt = FORMATS[s.format]
        size = (s.width, s.height)
        color = self._keep(self.ctx.renderbuffer(size, 4, samples=self.samples, dtype=dt))
        depth = self._keep(self.ctx.depth_renderbuffer(size, samples=self.samples))
        self.fbo = self._keep(self.ctx.framebuffer([color], depth))
        if self.samples:
            resolved = self._keep(self.ctx.renderbuffer(size, 4, dtype=dt))
            self.resolve_fbo = self._keep(self.ctx.framebuffer([resolved]))
        else:
            self.resolve_fbo = self.fbo

    def _setup_object(self, obj: Object) -> tuple:
        prog = gl.program("object.vert", "object.frag", {_SHADER_DEFINE[obj.shader]: 1})
        vbo, ibo = self._mesh(obj)
        vao = self._keep(self.ctx.vertex_array(prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo))
        m = {**mat.DEFAULTS, **obj.material}
        uniforms = {
            "albedo": tuple(float(v) for v in m["albedo"]), "weight": float(m["weight"]),
            "fresnelScale": float(m["fresnel_scale"]), "fresnelPower": float(m["fresnel_power"]),
            "fresnelMode": mat.FRESNEL_MODES.index(m["fresnel"]), "eta": float(m["eta"]),
            "etaRGB": tuple(float(v) for v in m["eta_rgb"]), "roughness": float(m["roughness"]),
            "metallic": float(m["metallic"]), "blinnExponent": mat.blinn_exponent(float(m["roughness"])),
            "useIrr": obj.diffuse is not None,
        }
        textures = {
            "specMap": self._cube(obj.specular.faces) if obj.specular is not None else self._dummy_cube,
            "diffMap": self._cube(obj.diffuse.faces) if obj.diffuse is not None else self._dummy_cube,
            "preLo": self._dummy_cube, "preHi": self._dummy_cube,
        }
        uniforms["preT"] = 0.0
        if obj.shader == "pbr":
            cube = obj.prefiltered if obj.prefiltered is not None else obj.specular
            levels = cube.levels
            lo, hi, t = mat.prefilter_levels(cube.roughness, len(levels), float(m["roughness"]))
            textures["preLo"], textures["preHi"] = self._cube(levels[lo]), self._cube(levels[hi])
            uniforms["preT"] = t
            textures["brdfLut"] = self._brdf_lut()
        return prog, vao, uniforms, textures

    def _setup_ground(self) -> None:
        self.ground_vao = None
        if not (self.settings.ground and self.objects):
            return
        y = float(self.bmin[1])
        e = GROUND_EXTENT * self.radius
        cx, cz = float(self.center[0]), float(self.center[2])
        quad = np.array([[cx - e, y, cz - e], [cx - e, y, cz + e], [cx + e, y, cz + e],
                         [cx - e, y, cz - e], [cx + e, y, cz + e], [cx + e, y, cz - e]], np.float32)
        prog = gl.program("ground.vert", "ground.frag")
        vbo = self._keep(self.ctx.buffer(quad.tobytes()))
        self.ground_prog = prog
        self.ground_vao = self._keep(self.ctx.vertex_array(prog, [(vbo, "3f", "in_position")]))

    # ------------------------------------------------------------------ passes
    def _shadow_pass(self) -> None:
        if self._shadow_pass_done or not self.num_shadowed:
            self._shadow_pass_done = True
            return
        ctx, s = self.ctx, self.settings
        fbo = self._keep(ctx.framebuffer(depth_attachment=self.atlas))
        fbo.use()
        fbo.clear(depth=1.0)
        prog = gl.program("shadow_depth.vert", "shadow_depth.frag")
        vaos = self._depth_vaos
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE)
        ctx.polygon_offset = (1.5, 2.0)
        for vp, (x, y) in zip(self.light_vp, self.tiles, strict=True):
            fbo.viewport = (x, y, s.shadow_size, s.shadow_size)
            prog["lightViewProj"].write(gl_bytes(vp))
            for vao in vaos:
                vao.render(moderngl.TRIANGLES)
        ctx.polygon_offset = (0.0, 0.0)
        self._shadow_pass_done = True

    def _bind_lights(self, prog: moderngl.Program, unit: int) -> None:
        for i, (block, buf) in enumerate((("LightBlock", self.light_ubo), ("ShadowBlock", self.shadow_ubo))):
            if block in prog:
                prog[block].binding = i
                buf.bind_to_uniform_block(i)
        self.atlas.use(unit)
        values = {"numLights": min(len(self.light_dirs), MAX_LIGHTS), "numShadowed": self.num_shadowed,
                  "shadowAtlas": unit, "shadowNormalOffset": self.shadow_normal_offset,
                  "shadowBias": self.settings.shadow_bias, "tileMargin": self.tile_margin}
        for name, v in values.items():
            if name in prog:
                prog[name].value = v

    def render(self, camera: OrbitCamera | None = None) -> np.ndarray:
        """(H, W, 4) float32 linear radiance + coverage alpha, row 0 at the top."""
        ctx, s = self.ctx, self.settings
        cam = camera or s.camera
        self._shadow_pass()
        aspect = s.width / s.height
        near, far = cam.clip_range(self.center, self.radius)
        if self.ground_vao is not None:  # the ground reaches past the objects, toward and away from the eye
            far = cam.clip_range(self.center, self.radius * GROUND_EXTENT * 1.5)[1]
            near = max(min(near, 0.25 * cam.distance), far * 1e-4)
        view = cam.view()
        vp = cam.projection(aspect, near, far) @ view
        eye = tuple(float(v) for v in cam.eye)
        self.fbo.use()
        self.fbo.viewport = (0, 0, s.width, s.height)
        self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        if self.background is not None:
            ctx.disable(moderngl.DEPTH_TEST)
            prog = gl.program("fullscreen.vert", "skybox.frag")
            f = 1.0 / math.tan(math.radians(cam.fov) / 2)
            # row-major bytes of the world->camera rotation read as a column-major mat3 = its inverse
            prog["camToWorld"].write(np.ascontiguousarray(view[:3, :3], np.float32).tobytes())
            prog["tanHalf"].value = (aspect / f, 1.0 / f)
            self.background.use(0)
            prog["bgMap"].value = 0
            gl.fullscreen_quad(prog).render(vertices=3)
        ctx.enable(moderngl.DEPTH_TEST)
        if self._draws:  # depth pre-pass: light loops run once per pixel, and not on hidden ground
            depth_prog = gl.program("shadow_depth.vert", "shadow_depth.frag")
            depth_prog["lightViewProj"].write(gl_bytes(vp))
            ctx.color_mask = (False, False, False, False)
            for vao in self._depth_vaos:
                vao.render(moderngl.TRIANGLES)
            ctx.color_mask = (True, True, True, True)
            ctx.depth_func = "<="
        if self.ground_vao is not None:
            prog = self.ground_prog
            prog["viewProj"].write(gl_bytes(vp))
            prog["eye"].value = eye
            prog["hasBg"].value = self.background is not None
            prog["groundRest"].value = self.ground_rest
            (self.background or self._dummy_cube).use(0)
            prog["bgMap"].value = 0
            self._bind_lights(prog, 1)
            self.ground_vao.render(moderngl.TRIANGLES)
        for prog, vao, uniforms, textures in self._draws:
            prog["viewProj"].write(gl_bytes(vp))
            for name, v in {**uniforms, "eye": eye}.items():
                if name in prog:
                    prog[name].value = v
            unit = 0
            for name, tex in textures.items():
                if name in prog:
                    tex.use(unit)
                    prog[name].value = unit
                    unit += 1
            self._bind_lights(prog, unit)
            vao.render(moderngl.TRIANGLES)
        ctx.depth_func = "<"
        if self.resolve_fbo is not self.fbo:
            ctx.copy_framebuffer(self.resolve_fbo, self.fbo)
        raw = self.resolve_fbo.read(components=4, dtype="f4")
        img = np.frombuffer(raw, np.float32).reshape(s.height, s.width, 4)
        return np.ascontiguousarray(img[::-1])

    def release(self) -> None:
        for res in reversed(self._owned):
            res.release()
        self._owned.clear()


def render_scene(objects: list[Object], background: Cube | None, lights: Lights | None,
                 settings: RenderSettings) -> np.ndarray:
    """One frame of a scene (uploads, renders, releases)."""
    renderer = SceneRenderer(objects, background, lights, settings)
    try:
        return renderer.render()
    finally:
        renderer.release()
