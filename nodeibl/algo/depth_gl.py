"""Linear view depth of a scene (RenderToFBO's `depth` output, DepthOfField's input).

A separate depth-only draw of the same objects (and ground quad) with the renderer's own camera
matrices, into an R32F target at one sample per pixel centre: camera-space distance along the view
axis (-z_view), +inf where only the sky is seen. The numpy reference is the sphere ray caster
(`depth_reference`), the same hit test render_ref.py uses.
"""

from __future__ import annotations

from collections.abc import Sequence

import moderngl
import numpy as np

from .. import gl
from .camera import OrbitCamera, gl_bytes
from .render_ref import Sphere, _hit_spheres
from .render_resources import GLResources

_BACKGROUND = -1.0  # cleared value, turned into +inf after the read


def render_depth(renderer, camera: OrbitCamera | None = None) -> np.ndarray:
    """(H, W) float32 linear view depth for a `render_gl.SceneRenderer`'s scene; +inf = background."""
    from .render_gl import GROUND_EXTENT

    ctx, s = renderer.ctx, renderer.settings
    cam = camera or s.camera
    view, vp = renderer._matrices(cam)
    with GLResources() as res:
        tris = [o.mesh.positions[o.mesh.indices.reshape(-1)] for o in renderer.objects]
        if s.ground and renderer.objects:
            y, e = float(renderer.bmin[1]), GROUND_EXTENT * renderer.radius
            cx, cz = float(renderer.center[0]), float(renderer.center[2])
            quad = np.array([[cx - e, y, cz - e], [cx + e, y, cz - e], [cx + e, y, cz + e],
                             [cx - e, y, cz - e], [cx + e, y, cz + e], [cx - e, y, cz + e]], np.float32)
            tris.append(quad)
        color = res.keep(ctx.renderbuffer((s.width, s.height), 1, dtype="f4"))
        depth = res.keep(ctx.depth_renderbuffer((s.width, s.height)))
        fbo = res.keep(ctx.framebuffer([color], depth))
        fbo.use()
        fbo.viewport = (0, 0, s.width, s.height)
        fbo.clear(_BACKGROUND, 0.0, 0.0, 0.0, depth=1.0)
        if tris:
            prog = gl.program("view_depth.vert", "view_depth.frag")
            prog["viewProj"].write(gl_bytes(vp))
            prog["view"].write(gl_bytes(view))
            vbo = res.keep(ctx.buffer(np.ascontiguousarray(np.concatenate(tris), np.float32).tobytes()))
            vao = res.keep(ctx.vertex_array(prog, [(vbo, "3f", "in_position")]))
            ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
            ctx.enable(moderngl.DEPTH_TEST)
            ctx.depth_func = "<"
            vao.render(moderngl.TRIANGLES)
            ctx.disable(moderngl.DEPTH_TEST)
        raw = fbo.read(components=1, dtype="f4")
    out = np.frombuffer(raw, np.float32).reshape(s.height, s.width)[::-1].copy()
    out[out == _BACKGROUND] = np.inf
    return out


def depth_reference(spheres: Sequence[Sphere], camera: OrbitCamera, width: int, height: int) -> np.ndarray:
    """(H, W) linear view depth of analytic spheres by ray casting through pixel centres; +inf = none."""
    d = camera.ray_directions(width, height)
    t, _ = _hit_spheres(np.broadcast_to(camera.eye, d.shape), d, spheres)
    forward = -camera.view()[2, :3]
    return (t * (d @ forward)).astype(np.float32)
