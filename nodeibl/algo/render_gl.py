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
GROUND_CELLS = 16  # the shadow catcher's grid over the region shadows can reach (per axis)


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
    shadow_rest: str = "nearest"  # lights past shadow_lights: material.fold_remainder, or "unshadowed"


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
    fresnel = obj.material.get("fresnel", mat.DEFAULTS["fresnel"])
    if fresnel not in mat.FRESNEL_MODES:
        raise InputError(f"{where}: unknown fresnel mode '{fresnel}' (one of {', '.join(mat.FRESNEL_MODES)})")
    if obj.shader == "pbr" and obj.prefiltered is None and obj.specular is None:
        raise InputError(f"{where}: shader 'pbr' needs a 'prefiltered' (or 'specular') cube")


def inside(point: tuple[float, float, float], bounds: np.ndarray) -> bool:
    """Whether a point is in a (min, max) box (closed: on its faces counts as inside)."""
    b = np.asarray(bounds, np.float64)
    return bool(np.all(np.asarray(point) >= b[0]) and np.all(np.asarray(point) <= b[1]))


def closed_outward(positions: np.ndarray, indices: np.ndarray) -> bool:
    """Whether a mesh is a closed surface with counter-clockwise (front) faces outward: then from any
    eye outside it only front faces can be seen, and back faces need not be drawn at all. Vertices are
    welded by exact position only, so a mesh with a crack (or an open one, like Newell's teapot) is
    always drawn whole."""
    tris = np.asarray(indices, np.int64).reshape(-1, 3)
    if len(tris) == 0:
        return False
    _, weld = np.unique(np.asarray(positions, np.float64), axis=0, return_inverse=True)
    t = weld.reshape(-1)[tris]
    if np.any((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2])):
        return False
    # closed and consistently wound: every directed edge once, and its reverse once
    n = int(weld.max()) + 1
    a, b = np.concatenate([t[:, 0], t[:, 1], t[:, 2]]), np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    fwd, rev = np.sort(a * n + b), np.sort(b * n + a)
    if np.any(fwd[1:] == fwd[:-1]) or not np.array_equal(fwd, rev):
        return False
    p = np.asarray(positions, np.float64)[tris]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) > 0.0  # outward: volume > 0


def watertight(positions: np.ndarray, indices: np.ndarray) -> bool:
    """Whether a mesh encloses a volume, outward: every edge shared by exactly two triangles once vertices
    closer than 1e-6 of its size are welded (a UV sphere's seam) and the triangles that welding collapses
    (its poles) dropped. Two-interface refraction needs that."""
    pos = np.asarray(positions, np.float64)
    tris = np.asarray(indices, np.int64).reshape(-1, 3)
    if len(pos) == 0 or len(tris) == 0:
        return False
    q = max(float(np.ptp(pos, axis=0).max()), 1e-30) * 1e-6
    _, weld = np.unique(np.round(pos / q), axis=0, return_inverse=True)
    t = weld.reshape(-1)[tris]
    keep = (t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])
    t, tris = t[keep], tris[keep]
    if len(t) == 0:
        return False
    n = int(weld.max()) + 1
    a, b = np.concatenate([t[:, 0], t[:, 1], t[:, 2]]), np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    fwd, rev = np.sort(a * n + b), np.sort(b * n + a)
    if np.any(fwd[1:] == fwd[:-1]) or not np.array_equal(fwd, rev):
        return False
    p = pos[tris]
    return float(np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])).sum()) > 0.0


def opening_caps(positions: np.ndarray, indices: np.ndarray) -> list[np.ndarray] | None:
    """The openings of an open mesh, each as its boundary loop's points plus their centroid: the corners of
    a fan that caps it. Where the mesh and its caps make closed, consistently wound parts, each outward
    (positive volume), an eye outside the mesh's box sees a back face only through an opening: along the
    ray, the first crossing of the capped surface is front-facing, so it is a cap nearer than that back
    face. Back faces then need drawing only inside the caps' screen rectangles. None where that does not
    hold (no boundary, a non-manifold or inconsistently wound edge, a branching boundary, an inward part)."""
    tris = np.asarray(indices, np.int64).reshape(-1, 3)
    pos = np.asarray(positions, np.float64)
    if len(tris) == 0:
        return None
    uniq, weld = np.unique(pos, axis=0, return_inverse=True)
    t = weld.reshape(-1)[tris]
    t = t[(t[:, 0] != t[:, 1]) & (t[:, 1] != t[:, 2]) & (t[:, 0] != t[:, 2])]
    n = len(uniq)
    a, b = np.concatenate([t[:, 0], t[:, 1], t[:, 2]]), np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    fwd = np.sort(a * n + b)
    if np.any(fwd[1:] == fwd[:-1]):
        return None  # an edge used twice the same way: non-manifold or inconsistently wound
    rev = b * n + a
    at = np.minimum(np.searchsorted(fwd, rev), len(fwd) - 1)
    open_edge = fwd[at] != rev  # b -> a has no a -> b: a boundary edge a -> b
    ba, bb = a[open_edge], b[open_edge]
    if len(ba) == 0 or np.any(np.diff(np.sort(ba)) == 0) or np.any(np.diff(np.sort(bb)) == 0):
        return None  # no opening, or a boundary vertex where two openings touch
    nxt = dict(zip(ba.tolist(), bb.tolist(), strict=True))
    loops, seen, _caps = [], set(), []
    for start in nxt:
        if start in seen:
            continue
        loop = [start]
        seen.add(start)
        v = nxt[start]
        while v != start:
            if v in seen or v not in nxt:
                return None
            loop.append(v)
            seen.add(v)
            v = nxt[v]
        loops.append(np.array(loop))
    # cap fans (centroid, b, a) pair every boundary edge a -> b with its reverse
    centroids = np.array([uniq[lp].mean(axis=0) for lp in loops])
    allp = np.vstack([uniq, centroids])
    cap = [np.stack([np.full(len(lp), n + k), np.roll(lp, -1), lp], axis=1) for k, lp in enumerate(loops)]
    closed = np.vstack([t, *cap])
    comp = components(len(allp), np.concatenate([closed[:, :2], closed[:, 1:]]))
    p = allp[closed]
    vol = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    _, part = np.unique(comp[closed[:, 0]], return_inverse=True)
    if np.any(np.bincount(part.reshape(-1), weights=vol) <= 0.0):
        return None
    return [np.vstack([uniq[lp], centroids[k]]) for k, lp in enumerate(loops)]


def components(n: int, edges: np.ndarray) -> np.ndarray:
    """Connected-component label (the smallest vertex index in it) of each of n vertices: hook every
    edge's roots to the smaller one, then compress paths, until nothing changes (a few rounds)."""
    lab = np.arange(n)
    while True:
        a, b = lab[edges[:, 0]], lab[edges[:, 1]]
        low = np.minimum(a, b)
        new = lab.copy()
        np.minimum.at(new, a, low)
        np.minimum.at(new, b, low)
        while True:
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, lab):
            return lab
        lab = new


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


class SceneRenderer:
    """GPU resources for one scene; `render(camera)` may be called many times. Call `release()`."""

    def __init__(self, objects: list[Object], background: Cube | None, lights: Lights | None,
                 settings: RenderSettings) -> None:
        for k, o in enumerate(objects):
            validate_object(o, f"objects[{k}]")
        if settings.shadow_rest not in mat.SHADOW_REST:
            raise InputError(f"shadow_rest must be one of {', '.join(mat.SHADOW_REST)}, got '{settings.shadow_rest}'")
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
            self._back = None
            self._back_vaos: dict = {}
            self._setup_lights(objects, lights)
            self._setup_targets()
            self._closed = [closed_outward(o.mesh.positions, o.mesh.indices) for o in objects]
            self._caps = [None if c else opening_caps(o.mesh.positions, o.mesh.indices)
                          for o, c in zip(objects, self._closed, strict=True)]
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

    def _chain(self, cube: Cube) -> moderngl.TextureCube:
        """The environment with box mips for `accurate` pbr (material.fis_source / box_chain)."""
        key = ("chain", id(cube.faces))
        if key not in self._cubes:
            f = mat.fis_source(cube)
            n = f.shape[1]
            tex = self._keep(self.ctx.texture_cube((n, n), 3, dtype="f4"))
            for i in range(6):
                tex.write(i, np.ascontiguousarray(f[i]).tobytes())
            tex.build_mipmaps()
            tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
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

    @staticmethod
    def _two_interface(obj: Object) -> bool:
        """Refraction through both interfaces: refracting shaders on closed meshes, unless `interfaces = one`."""
        m = {**mat.DEFAULTS, **obj.material}
        return (obj.shader in ("refraction", "chromatic_dispersion") and m.get("interfaces", "two") == "two"
                and watertight(obj.mesh.positions, obj.mesh.indices))

    def _back_targets(self) -> tuple[moderngl.Texture, moderngl.Texture]:
        """Per-pixel nearest back face of one refracting mesh (position, normal): shared by all of them,
        each redrawn just before its object (`_back_pass`)."""
        if getattr(self, "_back", None) is None:
            s = self.settings
            size = (s.width, s.height)
            pos = self._keep(self.ctx.texture(size, 4, dtype="f4"))
            nrm = self._keep(self.ctx.texture(size, 4, dtype="f4"))
            for t in (pos, nrm):
                t.filter = (moderngl.LINEAR, moderngl.LINEAR)
                t.repeat_x = t.repeat_y = False
            depth = self._keep(self.ctx.depth_renderbuffer(size))
            fbo = self._keep(self.ctx.framebuffer([pos, nrm], depth))
            self._back = (pos, nrm, fbo)
        return self._back[0], self._back[1]

    def _back_pass(self, obj: Object, vp: np.ndarray, eye_inside: bool) -> None:
        """Fill the back-face targets for one mesh (cleared only, so the shader falls back to one
        interface, when the eye is inside it)."""
        pos, nrm, fbo = self._back
        s, ctx = self.settings, self.ctx
        fbo.use()
        fbo.viewport = (0, 0, s.width, s.height)
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        if not eye_inside:
            prog = gl.program("object.vert", "backface.frag")
            vbo, ibo = self._mesh(obj)
            key = ("back", id(obj.mesh))
            if key not in self._back_vaos:
                self._back_vaos[key] = self._keep(ctx.vertex_array(
                    prog, [(vbo, "3f 3f", "in_position", "in_normal")], ibo))
            prog["viewProj"].write(gl_bytes(vp))
            ctx.enable(moderngl.CULL_FACE)
            ctx.cull_face = "front"
            self._back_vaos[key].render(moderngl.TRIANGLES)
            ctx.cull_face = "back"
            ctx.disable(moderngl.CULL_FACE)
        self.fbo.use()
        self.fbo.viewport = (0, 0, s.width, s.height)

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
            if s.shadow_rest == "nearest":
                self.light_colors = mat.fold_remainder(self.light_dirs, self.light_colors, self.num_shadowed)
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
        self.light_vp: list[np.ndarray] = []
        self.tiles: list[tuple[int, int]] = []
        r = self.radius * 1.02
        self.shadow_normal_offset = 1.5 * (2 * r / s.shadow_size)
        margin = 0.5 / s.shadow_size  # half a texel: the 2x2 compare taps never reach a neighbour tile
        self.tile_margin = margin / grid  # in atlas uv
        self.shadow_atlas_vp: list[np.ndarray] = []
        for i in range(k):
            view = look_at(self.center + self.light_dirs[i] * 2 * r, self.center)
            vp = orthographic(r, r, r, 3 * r) @ view
            self.light_vp.append(vp)
            tx, ty = i % grid, i // grid
            self.tiles.append((tx * s.shadow_size, ty * s.shadow_size))
            # clip -> atlas uv of the tile and light depth minus the bias, in one matrix
            to_atlas = np.array([[0.5 / grid, 0, 0, (tx + 0.5) / grid], [0, 0.5 / grid, 0, (ty + 0.5) / grid],
                                 [0, 0, 0.5, 0.5 - s.shadow_bias], [0, 0, 0, 1.0]])
            m = to_atlas @ vp
            self.shadow_atlas_vp.append(m)
            shadows[i] = m.T  # column-major for GLSL
            tiles[i] = [(tx + margin) / grid, (ty + margin) / grid, (tx + 1 - margin) / grid,
                        (ty + 1 - margin) / grid]
        self.light_ubo = self._keep(self.ctx.buffer(np.concatenate([dirs, colors]).tobytes()))
        self.shadow_ubo = self._keep(self.ctx.buffer(shadows.tobytes() + tiles.tobytes()))
        self.tile_rects = tiles
        self._shadow_pass_done = False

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
        if obj.shader == "pbr" and m.get("quality", "realtime") == "accurate":
            defines["PBR_ACCURATE"] = 1
            defines["FIS_SAMPLES"] = mat.FIS_SAMPLES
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
            textures["backPos"], textures["backNrm"] = self._back_targets()
        if obj.shader == "pbr" and m.get("quality", "realtime") == "accurate":
            textures["envChain"] = self._chain(obj.specular if obj.specular is not None else obj.prefiltered)
            size0 = textures["envChain"].size[0]
            uniforms["envLevels"] = float(int(math.log2(size0)) + 1)
            uniforms["fisH"] = mat.fis_table(float(m["roughness"]), mat.FIS_SAMPLES, size0).tobytes()
        if obj.shader == "pbr":
            cube = obj.prefiltered if obj.prefiltered is not None else obj.specular
            levels = cube.levels
            lo, hi, t = mat.prefilter_levels(cube.roughness, len(levels), float(m["roughness"]))
            textures["preLo"], textures["preHi"] = self._cube(levels[lo]), self._cube(levels[hi])
            uniforms["preT"] = t
            textures["brdfLut"] = self._brdf_lut()
        return prog, vao, uniforms, textures

    def _setup_ground(self) -> None:
        """The catcher as a grid of cells, each drawn with the shadowed lights whose tile it can reach.

        Its normal is +Y everywhere, so the unshadowed lights' sum is one constant of the scene, and a
        shadowed light's atlas position is affine in the ground's (x, z). Where that position falls outside
        the light's tile its visibility is exactly 1 (lights.glsl `shadowLookup`), so a cell skips those
        lights and adds their weight as a constant: the same sum, with a fraction of the lookups.
        """
        self.ground_vao = self.ground_ubo = None
        if not (self.settings.ground and self.objects):
            return
        k = self.num_shadowed
        y = float(self.bmin[1])
        e = GROUND_EXTENT * self.radius
        cx, cz = float(self.center[0]), float(self.center[2])
        lum = self.light_colors @ mat.LUMINANCE if len(self.light_dirs) else np.zeros(0)
        weight = lum * np.maximum(self.light_dirs[:, 1], 0.0) / math.pi if len(lum) else np.zeros(0)
        total = float(weight.sum())
        rest = float(weight[k:].sum())
        # per shadowed light: d(atlas u, v, depth)/dx, /dz and the value at x = z = 0 (offset receiver)
        ry = y + self.shadow_normal_offset
        block = np.zeros((4, MAX_SHADOWED, 4), np.float32)
        up = [i for i in range(k) if weight[i] > 0] if total > 1e-12 else []
        for i in up:
            m = self.shadow_atlas_vp[i]
            block[0, i, :3], block[0, i, 3] = m[:3, 0], weight[i]
            block[1, i, :3] = m[:3, 2]
            block[2, i, :3] = m[:3, 1] * ry + m[:3, 3]
            block[3, i] = self.tile_rects[i]
        self.ground_ubo = self._keep(self.ctx.buffer(block.tobytes()))
        self.ground_inv_total = 1.0 / total if total > 1e-12 else 1.0
        grid = max(1, math.ceil(math.sqrt(k)))
        xs, zs = self._ground_grid(block, up, grid, cx, cz, e)
        x0, z0 = np.meshgrid(xs[:-1], zs[:-1], indexing="ij")
        x1, z1 = np.meshgrid(xs[1:], zs[1:], indexing="ij")
        x0, z0, x1, z1 = (v.reshape(-1) for v in (x0, z0, x1, z1))
        # which lights' tiles each cell can reach: the bounding box of its corners' atlas positions
        corners = np.stack([np.stack([x0, z0], -1), np.stack([x1, z0], -1), np.stack([x0, z1], -1),
                            np.stack([x1, z1], -1)], axis=1)  # (cells, 4, 2)
        ups = np.array(up, np.int64)
        uv = (corners[:, :, None, :1] * block[0, ups, :2] + corners[:, :, None, 1:] * block[1, ups, :2]
              + block[2, ups, :2])  # (cells, 4, lights, 2)
        lo = np.stack([ups % grid, ups // grid], -1) / grid
        reach = np.all(uv.max(axis=1) >= lo, -1) & np.all(uv.min(axis=1) <= lo + 1.0 / grid, -1)
        groups: dict[tuple[int, ...], list[np.ndarray]] = {}
        for c in range(len(x0)):
            quad = [[x0[c], y, z0[c]], [x0[c], y, z1[c]], [x1[c], y, z1[c]],
                    [x0[c], y, z0[c]], [x1[c], y, z1[c]], [x1[c], y, z0[c]]]
            groups.setdefault(tuple(int(i) for i in ups[reach[c]]), []).append(np.array(quad, np.float32))
        vertices, self.ground_draws = [], []
        for reached, quads in groups.items():
            first = sum(len(v) for v in vertices)
            vertices.append(np.concatenate(quads))
            index = np.zeros(MAX_SHADOWED, np.int32)
            index[:len(reached)] = reached
            skipped = float(weight[up].sum() - weight[list(reached)].sum()) if up else 0.0
            const = rest + skipped if total > 1e-12 else 1.0
            self.ground_draws.append((first, 6 * len(quads), index.tobytes(), len(reached), const))
        prog = gl.program("ground.vert", "ground.frag")
        vbo = self._keep(self.ctx.buffer(np.concatenate(vertices).tobytes()))
        self.ground_prog = prog
        self.ground_vao = self._keep(self.ctx.vertex_array(prog, [(vbo, "3f", "in_position")]))

    @staticmethod
    def _ground_grid(block: np.ndarray, up: list[int], grid: int, cx: float, cz: float, e: float,
                     cells: int = GROUND_CELLS) -> tuple[np.ndarray, np.ndarray]:
        """Cell edges in x and z: a cells x cells grid over the part of the ground any shadow can reach
        (where some light's atlas position lands in its tile), plus the bands around it."""
        lo, hi = np.array([cx - e, cz - e]), np.array([cx + e, cz + e])
        pts = []
        for i in up:
            jac = np.array([block[0, i, :2], block[1, i, :2]], np.float64).T  # d(u, v)/d(x, z)
            if abs(np.linalg.det(jac)) < 1e-12:
                return np.linspace(lo[0], hi[0], cells + 1), np.linspace(lo[1], hi[1], cells + 1)
            t0 = np.array([i % grid, i // grid], np.float64) / grid
            for du in (0.0, 1.0):
                for dv in (0.0, 1.0):
                    uv = t0 + np.array([du, dv]) / grid
                    pts.append(np.linalg.solve(jac, uv - block[2, i, :2]))
        if not pts:
            return np.array([lo[0], hi[0]]), np.array([lo[1], hi[1]])
        pts = np.array(pts)
        a, b = np.clip(pts.min(axis=0), lo, hi), np.clip(pts.max(axis=0), lo, hi)
        axes = []
        for d in range(2):
            inner = np.linspace(a[d], b[d], cells + 1) if b[d] > a[d] else np.array([a[d]])
            axes.append(np.unique(np.concatenate([[lo[d]], inner, [hi[d]]])))
        return axes[0], axes[1]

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
            for vao, closed in zip(vaos, self._closed, strict=True):
                # the light sits outside the objects' sphere: a closed mesh's nearest faces face it
                self._draw_faces(vao, front_only=closed)
        ctx.polygon_offset = (0.0, 0.0)
        self._shadow_pass_done = True

    def _bind_lights(self, prog: moderngl.Program, unit: int) -> None:
        blocks = (("LightBlock", self.light_ubo), ("ShadowBlock", self.shadow_ubo), ("GroundBlock", self.ground_ubo))
        for i, (block, buf) in enumerate(blocks):
            if block in prog and buf is not None:
                prog[block].binding = i
                buf.bind_to_uniform_block(i)
        self.atlas.use(unit)
        values = {"numLights": min(len(self.light_dirs), MAX_LIGHTS), "numShadowed": self.num_shadowed,
                  "shadowAtlas": unit, "shadowNormalOffset": self.shadow_normal_offset,
                  "shadowBias": self.settings.shadow_bias, "tileMargin": self.tile_margin}
        for name, v in values.items():
            if name in prog:
                prog[name].value = v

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
                self._back_pass(obj, vp, eye_inside=not outside)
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
