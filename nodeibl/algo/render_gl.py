"""GL renderer of RenderToFBO and the GUI viewport: objects lit by cubes, skybox, shadow-catching ground.

`SceneRenderer` uploads a scene once (meshes, cubes, lights, shadow atlas) and then renders any
camera into a float framebuffer (MSAA resolved), so the viewport can orbit without re-uploading;
`render_scene` is the one-shot form used by the node. Shading follows `material.py` exactly; the
numpy reference in `render_ref.py` is its test oracle.

Shadows: the K strongest lights get a depth tile each in one square atlas, rendered with an
orthographic projection fitted to the objects' bounding sphere; receivers outside a tile are lit.

A frame (`draw`): depth clear, objects (front faces, then back faces: of an open mesh only inside its
openings' screen rectangles, `opening_caps`), the ground, then the sky in the samples nothing covered
(with MSAA inside the resolve pass, and outside the objects' screen rectangle the sky alone, no sample
fetches). What it is shaped by, measured on
Mesa llvmpipe (the node and the viewport run on it here): llvmpipe executes both sides of a branch on
masked SIMD lanes but real loops with uniform bounds, and under MSAA it shades 4x4 blocks even when
every sample failed the depth test. So light loops come split (shadowed / unshadowed), are bounded
by the post-depth coverage (lights.glsl), and the ground is cut into cells that each loop only over
the shadow maps that can reach them.

The module split: mesh topology (mesh_topology.py), settings and owned GL objects
(render_resources.py), shadow atlas and ground (render_shadows.py); this module sets objects up and
draws frames.
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from .. import gl
from ..datatypes import Cube, Lights, Object
from ..errors import InputError
from . import env_lights, pbr_vndf
from . import material as mat
from .camera import OrbitCamera, gl_bytes
from .mesh import is_sphere
from .mesh_topology import closed_outward, components, opening_caps, watertight
from .render_resources import FORMATS, GLResources, RenderSettings, inside, scene_bounds, validate_object
from .render_shadows import GROUND_CELLS, GROUND_EXTENT, MAX_LIGHTS, MAX_SHADOWED, ShadowsAndGround

__all__ = ["FORMATS", "GROUND_CELLS", "GROUND_EXTENT", "MAX_LIGHTS", "MAX_SHADOWED", "RenderSettings",
           "SceneRenderer", "closed_outward", "components", "inside", "merge_rects", "opening_caps",
           "render_scene", "scene_bounds", "validate_object", "watertight"]
_SHADER_DEFINE = {s: "SHADER_" + s.upper() for s in mat.SHADERS}


def merge_rects(rects: list[tuple[int, int, int, int]]) -> list[tuple[int, int, int, int]]:
    """Pixel rectangles (x, y, w, h) with overlapping ones joined where their union box is no larger than
    both, so no area is drawn twice for nothing."""
    boxes = [[x, y, x + w, y + h] for x, y, w, h in rects if w > 0 and h > 0]
    merged = True
    while merged:
        merged = False
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                p, q = boxes[i], boxes[j]
                u = [min(p[0], q[0]), min(p[1], q[1]), max(p[2], q[2]), max(p[3], q[3])]
                area = (u[2] - u[0]) * (u[3] - u[1])
                if area <= (p[2] - p[0]) * (p[3] - p[1]) + (q[2] - q[0]) * (q[3] - q[1]):
                    boxes[i] = u
                    del boxes[j]
                    merged = True
                    break
            if merged:
                break
    return [(x0, y0, x1 - x0, y1 - y0) for x0, y0, x1, y1 in boxes]


class SceneRenderer(ShadowsAndGround, GLResources):
    """GPU resources for one scene; `render(camera)` may be called many times. Use it as a context
    manager (`with SceneRenderer(...) as r:`) or call `release()`."""

    def __init__(self, objects: list[Object], background: Cube | None, lights: Lights | None,
                 settings: RenderSettings) -> None:
        for k, o in enumerate(objects):
            validate_object(o, f"objects[{k}]")
        if settings.shadow_rest not in mat.SHADOW_REST:
            raise InputError(f"shadow_rest must be one of {', '.join(mat.SHADOW_REST)}, got '{settings.shadow_rest}'")
        if settings.format not in FORMATS:
            raise InputError(f"format must be one of {', '.join(FORMATS)}, got '{settings.format}'")
        GLResources.__init__(self)
        self.settings = settings
        self.objects = objects
        self.max_samples = int(self.ctx.max_samples)
        self.samples = min(settings.samples, self.max_samples) if settings.samples > 1 else 0
        self.bmin, self.bmax = scene_bounds(objects)
        self.center = (self.bmin + self.bmax) / 2
        self.radius = max(float(np.linalg.norm(self.bmax - self.bmin)) / 2, 1e-6)
        try:
            self.background = self._cube(background.faces) if background is not None else None
            self._dummy_cube = self._cube(np.zeros((6, 1, 1, 3), np.float32))
            self._back = None
            self._back_vaos: dict = {}
            self._setup_lights(objects, lights)
            self._setup_targets()
            self._closed = [closed_outward(o.mesh.positions, o.mesh.indices) for o in objects]
            depth_prog = gl.program("shadow_depth.vert", "shadow_depth.frag")
            self._depth_vaos = [self._keep(self.ctx.vertex_array(depth_prog, [(vbo, "3f 12x", "in_position")],
                                                                 ibo))
                                for vbo, ibo in (self._mesh(o) for o in objects)]
            # the shadow atlas first: llvmpipe rasterises it on its own threads while the numpy set-up
            # below (opening caps, pbr's env lights and residual chain) runs here
            self._shadow_pass()
            self._caps = [None if c else opening_caps(o.mesh.positions, o.mesh.indices)
                          for o, c in zip(objects, self._closed, strict=True)]
            self._draws = [self._setup_object(o) for o in objects]
            self._setup_ground()
        except BaseException:
            self.release()  # a refused scene must not leak GL objects into the thread's context
            raise

    @staticmethod
    def _two_interface(obj: Object) -> bool:
        """Refraction through both interfaces: refracting shaders on closed meshes, unless `interfaces = one`."""
        m = {**mat.DEFAULTS, **obj.material}
        return (obj.shader in ("refraction", "chromatic_dispersion") and m.get("interfaces", "two") == "two"
                and watertight(obj.mesh.positions, obj.mesh.indices))

    def _face_targets(self) -> tuple[moderngl.Texture, moderngl.Texture, moderngl.Framebuffer]:
        s = self.settings
        size = (s.width, s.height)
        pos = self._keep(self.ctx.texture(size, 4, dtype="f4"))
        nrm = self._keep(self.ctx.texture(size, 4, dtype="f4"))
        for t in (pos, nrm):
            t.filter = (moderngl.LINEAR, moderngl.LINEAR)
            t.repeat_x = t.repeat_y = False
        depth = self._keep(self.ctx.depth_renderbuffer(size))
        return pos, nrm, self._keep(self.ctx.framebuffer([pos, nrm], depth))

    def _back_targets(self) -> tuple[moderngl.Texture, ...]:
        """Per-pixel nearest back face and nearest front face of one refracting mesh (position, normal
        each): shared by all of them, each redrawn just before its object (`_back_pass`)."""
        if getattr(self, "_back", None) is None:
            self._back = (self._face_targets(), self._face_targets())
        (bpos, bnrm, _), (fpos, fnrm, _) = self._back
        return bpos, bnrm, fpos, fnrm

    def _back_pass(self, obj: Object, vp: np.ndarray, eye_inside: bool, front: bool = True) -> None:
        """Fill the back- and (if `front`: the shader reads them) front-face targets for one mesh (cleared
        only, so the shader falls back to one interface, when the eye is inside it)."""
        s, ctx = self.settings, self.ctx
        for (_, _, fbo), cull in zip(self._back[:2 if front else 1], ("front", "back"), strict=False):
            fbo.use()
            fbo.viewport = (0, 0, s.width, s.height)
            fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
            if eye_inside:
                continue
            prog = gl.program("object.vert", "backface.frag")
            vbo, ibo = self._mesh(obj)
            key = ("back", id(obj.mesh))
            if key not in self._back_vaos:
                self._back_vaos[key] = self._keep(ctx.vertex_array(
                    prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo))
            prog["viewProj"].write(gl_bytes(vp))
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = cull
            self._back_vaos[key].render(moderngl.TRIANGLES)
            ctx.cull_face = "back"
            ctx.disable(moderngl.CULL_FACE)
        self.fbo.use()
        self.fbo.viewport = (0, 0, s.width, s.height)

    def _setup_targets(self) -> None:
        """Framebuffers reused by every frame. With MSAA, colour and depth are multisampled textures that
        the resolve pass (resolve_sky.frag) reads; the resolved image lands in a single-sample buffer."""
        s = self.settings
        dt = FORMATS[s.format]
        size = (s.width, s.height)
        if self.samples:
            self.color_ms = self._keep(self.ctx.texture(size, 4, samples=self.samples, dtype=dt))
            self.depth_ms = self._keep(self.ctx.depth_texture(size, samples=self.samples))
            self.depth_ms.compare_func = ""  # read as depth values, not comparisons
            self.fbo = self._keep(self.ctx.framebuffer([self.color_ms], self.depth_ms))
            resolved = self._keep(self.ctx.renderbuffer(size, 4, dtype=dt))
            self.resolve_fbo = self._keep(self.ctx.framebuffer([resolved]))
        else:
            color = self._keep(self.ctx.renderbuffer(size, 4, dtype=dt))
            depth = self._keep(self.ctx.depth_renderbuffer(size))
            self.fbo = self.resolve_fbo = self._keep(self.ctx.framebuffer([color], depth))

    def _setup_object(self, obj: Object) -> tuple:
        m = {**mat.DEFAULTS, **obj.material}
        defines = {_SHADER_DEFINE[obj.shader]: 1}
        if m["fresnel"] == "dielectric":
            defines["FRESNEL_DIELECTRIC"] = 1
        two = self._two_interface(obj)
        if two:
            defines["TWO_INTERFACE"] = 1
            if not is_sphere(obj.mesh):
                defines["TIR_HOPS"] = 1
        if obj.shader == "pbr":
            defines["MAX_ENV_LIGHTS"] = env_lights.MAX_LIGHTS
            defines["HORIZON_LIFT"] = float(mat.HORIZON_LIFT)
            defines["HORIZON_MIX"] = float(mat.HORIZON_MIX)
        if obj.shader == "pbr" and m.get("quality", "realtime") == "accurate":
            defines["PBR_ACCURATE"] = 1
            defines["FIS_SAMPLES"] = int(m["accurate_samples"])
        prog = gl.program("object.vert", "object.frag", defines)
        vbo, ibo = self._mesh(obj)
        vao = self._keep(self.ctx.vertex_array(prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo))
        uniforms = {
            "albedo": tuple(float(v) for v in m["albedo"]), "weight": float(m["weight"]),
            "fresnelScale": float(m["fresnel_scale"]), "fresnelPower": float(m["fresnel_power"]),
            "eta": float(m["eta"]),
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
        if two:
            lo, hi = obj.mesh.bounds.astype(np.float64)
            uniforms["exitRange"] = float(np.linalg.norm(hi - lo)) * 1.001
            spec = obj.specular
            mean = mat.cube_mean_radiance(spec.faces) if spec is not None else np.zeros(3)
            uniforms["envMean"] = tuple(float(v) for v in mean)
            textures["backPos"], textures["backNrm"], textures["frontPos"], textures["frontNrm"] = \
                self._back_targets()
        if obj.shader == "pbr":
            self._setup_pbr(obj, m, uniforms, textures)
        return prog, vao, uniforms, textures

    def _setup_pbr(self, obj: Object, m: dict, uniforms: dict, textures: dict) -> None:
        """pbr's maps and uniforms: the prefiltered levels around the roughness and the DFG table, the env
        lights (env_lights.py) and, for `accurate`, the box-mipped (residual) environment."""
        count = int(m["env_lights"])
        rough = float(m["roughness"])
        dirs = energies = np.zeros((0, 3))
        cube = obj.prefiltered if obj.prefiltered is not None else obj.specular
        lo, hi, t = mat.prefilter_levels(cube.roughness, cube.level_count, rough)
        # the chain's levels are read (and uploaded) only where the residual's own level does not replace them
        own = None
        if m.get("quality", "realtime") != "accurate":
            own = env_lights.residual_prefilter(cube, count, rough, self.ctx)
        if own is None:
            textures["preLo"], textures["preHi"] = self._cube(cube.level(lo)), self._cube(cube.level(hi))
            uniforms["preT"] = t
        textures["brdfLut"] = self._brdf_lut()
        uniforms["preKernel"] = (1.0, 1.0, 1.0, 1.0)
        uniforms["envLightShare"] = 1.0
        uniforms["envTakeOut"] = True
        if m.get("quality", "realtime") == "accurate":
            src = obj.specular if obj.specular is not None else obj.prefiltered
            faces = None
            if count > 0:
                dirs, energies, faces = env_lights.accurate_lights(mat.fis_source(src), count, rough)
            textures["envChain"] = self._chain(src, faces, ("residual", count))
            size0 = textures["envChain"].size[0]
            uniforms["envLevels"] = float(int(math.log2(size0)) + 1)
            uniforms["fisU"] = mat.fis_table(int(m["accurate_samples"])).tobytes()
            uniforms["fisLod0"] = pbr_vndf.lod_constant(int(m["accurate_samples"]), size0)
        elif own is not None:
            dirs, energies, level = own
            textures["preLo"] = textures["preHi"] = self._cube(level)
            uniforms["preT"] = 0.0
            uniforms["envTakeOut"] = False
        else:
            lights = env_lights.realtime_lights(cube, count, rough)
            if lights is not None:
                dirs, energies, uniforms["preKernel"], uniforms["envLightShare"] = lights
        k = len(dirs)
        uniforms["numEnvLights"] = k
        pad = np.zeros((env_lights.MAX_LIGHTS, 3), np.float32)
        for name, a in (("envLightDir", dirs), ("envLightE", energies)):
            arr = pad.copy()
            arr[:k] = a
            uniforms[name] = arr.tobytes()

    # ------------------------------------------------------------------ passes
    def _matrices(self, cam: OrbitCamera) -> tuple[np.ndarray, np.ndarray]:
        """(view, view-projection) of a camera, with clip planes enclosing the objects (and the ground)."""
        s = self.settings
        near, far = cam.clip_range(self.center, self.radius)
        if self.ground_vao is not None:  # the ground reaches past the objects, toward and away from the eye
            far = cam.clip_range(self.center, self.radius * GROUND_EXTENT * 1.5)[1]
            near = max(min(near, 0.25 * cam.distance), far * 1e-4)
        view = cam.view()
        return view, cam.projection(s.width / s.height, near, far) @ view

    def _draw_objects(self, vp: np.ndarray, eye: tuple[float, float, float]) -> None:
        for (prog, vao, uniforms, textures), closed, caps, obj in zip(self._draws, self._closed, self._caps,
                                                                       self.objects, strict=True):
            mesh = obj.mesh
            outside = not inside(eye, mesh.bounds)
            if "backPos" in textures:
                self._back_pass(obj, vp, eye_inside=not outside, front="frontPos" in prog)
            prog["viewProj"].write(gl_bytes(vp))
            for name, v in {**uniforms, "eye": eye}.items():
                if name in prog:
                    if isinstance(v, bytes):
                        prog[name].write(v)
                    else:
                        prog[name].value = v
            unit = 0
            for name, tex in textures.items():
                if name in prog:
                    tex.use(unit)
                    prog[name].value = unit
                    unit += 1
            self._bind_lights(prog, unit)
            self._draw_faces(vao, front_only=closed and outside,
                             back_rects=self._cap_rects(caps, vp) if caps is not None and outside else None)

    def _cap_rects(self, caps: list[np.ndarray], vp: np.ndarray) -> list[tuple[int, int, int, int]] | None:
        """Screen rectangles (a pixel of margin) of an open mesh's opening caps; None (everywhere) where a cap
        reaches behind the eye."""
        rects = [self._screen_rect(pts, vp) for pts in caps]
        return None if any(r is None for r in rects) else merge_rects(rects)

    def _screen_rect(self, points: np.ndarray, vp: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel rectangle (x, y, w, h), a pixel of margin, holding the projection of the points' convex
        hull; None where one reaches behind the eye."""
        s = self.settings
        c = np.concatenate([points, np.ones((len(points), 1))], axis=1) @ vp.T
        if np.any(c[:, 3] <= 1e-6 * np.abs(c[:, :3]).max()):
            return None
        px = (c[:, :2] / c[:, 3:] * 0.5 + 0.5) * np.array([s.width, s.height])
        lo, hi = np.floor(px.min(axis=0)) - 1, np.ceil(px.max(axis=0)) + 1
        x0, y0 = int(min(max(lo[0], 0), s.width)), int(min(max(lo[1], 0), s.height))
        x1, y1 = int(min(max(hi[0], x0), s.width)), int(min(max(hi[1], y0), s.height))
        return x0, y0, x1 - x0, y1 - y0

    def _draw_faces(self, vao: moderngl.VertexArray, front_only: bool,
                    back_rects: list[tuple[int, int, int, int]] | None = None) -> None:
        """Front faces first, so back faces behind them fail the depth test (and skip their light loops);
        then the back faces, which open meshes show through their holes, unless `front_only`; with
        `back_rects` only inside those (scissored: under MSAA llvmpipe shades every block a triangle
        touches, even where the depth test fails in all its samples, so hidden back faces cost as much as
        seen ones unless they are not rasterised at all)."""
        ctx = self.ctx
        ctx.enable(moderngl.CULL_FACE)
        ctx.cull_face = "back"
        vao.render(moderngl.TRIANGLES)
        if not front_only:
            ctx.cull_face = "front"
            if back_rects is None:
                vao.render(moderngl.TRIANGLES)
            else:
                fbo = self.fbo  # only the frame's objects pass rectangles
                for rect in back_rects:
                    fbo.scissor = rect
                    vao.render(moderngl.TRIANGLES)
                fbo.scissor = None
            ctx.cull_face = "back"
        ctx.disable(moderngl.CULL_FACE)

    def _masks(self, color: bool | None = None, depth: bool | None = None) -> None:
        """Write masks of the frame's framebuffer (moderngl applies them when it is bound)."""
        if color is not None:
            self.fbo.color_mask = (color,) * 4
        if depth is not None:
            self.fbo.depth_mask = depth
        self.fbo.use()

    def draw(self, camera: OrbitCamera | None = None) -> None:
        """Queue one frame, resolved: `read()` (or `ctx.finish()`) waits for it.

        Order: objects (front faces first), then the ground, so hidden samples fail the depth test early
        and skip the light loops (lights.glsl). Then the sky: with MSAA the resolve pass fills the samples
        nothing covered (resolve_sky.frag); without, a far-plane triangle with LEQUAL does. Either way only
        depth is cleared. No depth pre-pass: with this order it measured slower on llvmpipe (it rasterises
        every triangle once more and saves no shading there).
        """
        ctx, s = self.ctx, self.settings
        cam = camera or s.camera
        self._shadow_pass()
        view, vp = self._matrices(cam)
        eye = tuple(float(v) for v in cam.eye)
        self.fbo.use()
        self.fbo.viewport = (0, 0, s.width, s.height)
        if self.samples or self.background is not None:  # every sample gets the sky or something nearer
            self._masks(color=False)
            self.fbo.clear(depth=1.0)
            self._masks(color=True)
        else:
            self.fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = "<"
        self._draw_objects(vp, eye)
        if self.ground_vao is not None:
            prog = self.ground_prog
            prog["viewProj"].write(gl_bytes(vp))
            prog["eye"].value = eye
            prog["hasBg"].value = self.background is not None
            prog["groundInvTotal"].value = self.ground_inv_total
            (self.background or self._dummy_cube).use(0)
            prog["bgMap"].value = 0
            self._bind_lights(prog, 1)
            for first, count, index, n, const in self.ground_draws:
                prog["groundList"].write(index)
                prog["numGround"].value = n
                prog["groundRest"].value = const
                self.ground_vao.render(moderngl.TRIANGLES, vertices=count, first=first)
        f = 1.0 / math.tan(math.radians(cam.fov) / 2)
        # row-major bytes of the world->camera rotation read as a column-major mat3 = its inverse
        sky = {"camToWorld": np.ascontiguousarray(view[:3, :3], np.float32).tobytes(),
               "tanHalf": (s.width / s.height / f, 1.0 / f)}
        if self.samples:
            ctx.disable(moderngl.DEPTH_TEST)
            self._resolve(vp, sky)
            ctx.enable(moderngl.DEPTH_TEST)
        elif self.background is not None:
            ctx.depth_func = "<="
            prog = gl.program("skybox.vert", "skybox.frag")
            prog["camToWorld"].write(sky["camToWorld"])
            prog["tanHalf"].value = sky["tanHalf"]
            self.background.use(0)
            prog["bgMap"].value = 0
            self._masks(depth=False)
            gl.fullscreen_quad(prog).render(vertices=3)
            self._masks(depth=True)
        ctx.depth_func = "<"
        ctx.disable(moderngl.DEPTH_TEST)  # the context is shared: leave GL's default state behind

    def covered_rect(self, vp: np.ndarray) -> tuple[int, int, int, int] | None:
        """Pixel rectangle (x, y, w, h) outside which no sample can be covered this frame: the objects'
        bounding box projected, a pixel of margin; None (the whole frame) with the ground or when the box
        reaches behind the eye."""
        if self.ground_vao is not None or not self.objects:
            return None if self.objects else (0, 0, 0, 0)
        corners = np.array([[x, y, z] for x in (self.bmin[0], self.bmax[0]) for y in (self.bmin[1], self.bmax[1])
                            for z in (self.bmin[2], self.bmax[2])])
        return self._screen_rect(corners, vp)

    def _resolve(self, vp: np.ndarray, sky: dict) -> None:
        """MSAA resolve + sky (resolve_sky.frag) inside the covered rectangle; outside it every sample is
        sky, so the sky alone is drawn there (skybox.frag: the same ray, alpha 0, no multisample fetches)
        or, without a background, cleared to zero."""
        s = self.settings
        fbo = self.resolve_fbo
        fbo.use()
        fbo.viewport = (0, 0, s.width, s.height)
        rect = self.covered_rect(vp)
        if rect is not None:
            x, y, w, h = rect
            bands = [(0, 0, s.width, y), (0, y + h, s.width, s.height - y - h), (0, y, x, h),
                     (x + w, y, s.width - x - w, h)]
            if self.background is None:
                fbo.clear(0.0, 0.0, 0.0, 0.0)
            else:
                prog = gl.program("skybox.vert", "skybox.frag")
                prog["camToWorld"].write(sky["camToWorld"])
                prog["tanHalf"].value = sky["tanHalf"]
                self.background.use(0)
                prog["bgMap"].value = 0
                for band in bands:
                    if band[2] > 0 and band[3] > 0:
                        fbo.scissor = band
                        gl.fullscreen_quad(prog).render(vertices=3)
            if w == 0 or h == 0:
                fbo.scissor = None
                return
            fbo.scissor = rect
        prog = gl.program("fullscreen.vert", "resolve_sky.frag")
        self.color_ms.use(0)
        self.depth_ms.use(1)
        (self.background or self._dummy_cube).use(2)
        prog["colorMS"].value, prog["depthMS"].value, prog["bgMap"].value = 0, 1, 2
        prog["samples"].value = self.samples
        prog["hasBg"].value = self.background is not None
        prog["camToWorld"].write(sky["camToWorld"])
        prog["tanHalf"].value = sky["tanHalf"]
        gl.fullscreen_quad(prog).render(vertices=3)
        fbo.scissor = None

    def read(self) -> np.ndarray:
        """The last frame: (H, W, 4) float32 linear radiance + coverage alpha, row 0 at the top."""
        s = self.settings
        raw = self.resolve_fbo.read(components=4, dtype="f4")
        img = np.frombuffer(raw, np.float32).reshape(s.height, s.width, 4)
        return np.ascontiguousarray(img[::-1])

    def render(self, camera: OrbitCamera | None = None) -> np.ndarray:
        """(H, W, 4) float32 linear radiance + coverage alpha, row 0 at the top."""
        self.draw(camera)
        return self.read()


def render_scene(objects: list[Object], background: Cube | None, lights: Lights | None,
                 settings: RenderSettings) -> np.ndarray:
    """One frame of a scene (uploads, renders, releases)."""
    with SceneRenderer(objects, background, lights, settings) as renderer:
        return renderer.render()
