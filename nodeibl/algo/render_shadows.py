"""Shadow maps and the shadow-catching ground of the GL renderer (mixed into render_gl.SceneRenderer).

The K strongest lights get a depth tile each in one square atlas, rendered with an orthographic
projection fitted to the objects' bounding sphere; receivers outside a tile are lit. The ground is a
grid of cells, each looping only over the shadow maps that can reach it (lights.glsl).
"""

from __future__ import annotations

import math

import moderngl
import numpy as np

from .. import gl
from ..datatypes import Lights, Object
from ..errors import InputError
from . import material as mat
from .camera import gl_bytes, look_at, orthographic

GROUND_EXTENT = 20.0  # ground half size in scene radii (render_ref uses the same)
MAX_LIGHTS = 1024  # lights.glsl: the per-pixel loops of `lit` (beyond it only ambients see them)
MAX_SHADOWED = 256  # lights.glsl: lights with a shadow-map tile
GROUND_CELLS = 16  # the shadow catcher's grid over the region shadows can reach (per axis)


class ShadowsAndGround:
    """Light order, shadow atlas, its depth pass, the lights' uniform blocks and the ground cells. Needs
    the host's `ctx`, `settings`, `objects`, `radius`, `center`, `bmin`, `_keep` and `_draw_faces`."""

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
            elif s.shadow_rest == "cluster":
                self.light_dirs, self.light_colors = mat.cluster_lights(self.light_dirs, self.light_colors,
                                                                        self.num_shadowed)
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
        ctx.disable(moderngl.DEPTH_TEST)  # the context is shared: GL's default state until a frame sets its own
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
