"""The Mesh node: a primitive, Newell's teapot or an OBJ file, placed by translate/rotate/scale."""

from __future__ import annotations

from typing import Any

from nodeibl.algo import mesh as meshalgo
from nodeibl.algo import shapes
from nodeibl.errors import InputError
from nodeibl.params import Bool, Enum, Float, Int, Path, Vec3
from nodeibl.peaks import KIB, check_limit
from nodeibl.registry import NodeType, Output, register


@register
class MeshNode(NodeType):
    type_name = "Mesh"
    category = "Geometry"
    doc = ("A triangle mesh: UV sphere, cube, torus, plane, dodecahedron, icosahedron, Newell's teapot "
           "or an OBJ file. Normalize, then scale, rotate (XYZ Euler degrees) and translate.")
    inputs = ()
    outputs = (Output("mesh", "mesh", "positions, unit normals, uvs, triangle indices"),)
    params = (
        Enum("shape", "sphere", shapes.SHAPES, "what to build; obj reads `path`"),
        Path("path", "", "OBJ file (used when shape is obj); relative to the graph file",
             filters=(".obj",)),
        Int("subdivisions", 16, "sphere: rings (segments = 2x); torus: tube segments; teapot: quads "
            "per patch edge. Other shapes are exact and ignore it", min=1, max=256, soft_max=64),
        Bool("normalize", False, "centre the bounding box at the origin and scale to fit the unit sphere "
             "(before scale/rotate/translate); handy for scans in odd units"),
        Float("scale", 1.0, "uniform scale factor", min=1e-6, soft_min=0.01, soft_max=10.0),
        Vec3("rotate", (0.0, 0.0, 0.0), "Euler angles in degrees, XYZ order (as Blender's default)",
             soft_min=-180.0, soft_max=180.0),
        Vec3("translate", (0.0, 0.0, 0.0), "offset in world units", soft_min=-10.0, soft_max=10.0),
    )

    def check(self, params: dict[str, Any], connected: set[str]) -> list[str]:
        if params.get("shape") == "obj" and not str(params.get("path", "")).strip():
            return ["path: shape 'obj' needs an OBJ file"]
        return []

    def compute(self, ctx, inputs, params):
        shape = params["shape"]
        path = None
        if shape == "obj":
            resolved = ctx.resolve_path(params["path"])
            if not resolved.is_file():
                raise InputError(f"path: OBJ file not found: {resolved}")
            check_limit(obj_peak_bytes(resolved.stat().st_size), ctx.memory_limit)
            path = str(resolved)
        ctx.progress(0.0, f"building {shape}")
        mesh = shapes.make(shape, params["subdivisions"], path,
                           progress=lambda f: ctx.progress(0.9 * f, f"building {shape}"))
        if params["normalize"]:
            mesh = meshalgo.fit_unit_sphere(mesh)
        mesh = meshalgo.transform(mesh, params["translate"], params["rotate"], params["scale"])
        meshalgo.validate(mesh, f"mesh '{mesh.meta.get('name', shape)}'")
        lo, hi = mesh.bounds
        ctx.stats["vertices"] = int(len(mesh.positions))
        ctx.stats["triangles"] = int(len(mesh.indices))
        ctx.stats["bounds_min"] = [float(x) for x in lo]
        ctx.stats["bounds_max"] = [float(x) for x in hi]
        ctx.stats["normals_recomputed"] = int(mesh.meta.get("normals_recomputed", 0))
        if shape == "obj" and ctx.stats["normals_recomputed"]:
            ctx.warn(f"{ctx.stats['normals_recomputed']} missing or zero normals recomputed "
                     "(area-weighted smooth)")
        return {"mesh": mesh}

    @staticmethod
    def peak_bytes(params: dict[str, Any], inputs: dict[str, Any]) -> int:
        """Measured (tracemalloc): ~520 bytes per vertex for the sphere and torus grids ((s+1)(2s+1)
        vertices), ~750 for the teapot (32 patches of (s+1)^2); the exact shapes are tiny. An OBJ
        file's estimate needs its resolved size: compute checks `obj_peak_bytes` before parsing."""
        s = params["subdivisions"]
        shape = params["shape"]
        if shape in ("sphere", "torus"):
            return 560 * (s + 1) * (2 * s + 1) + 64 * KIB
        if shape == "teapot":
            return 800 * 32 * (s + 1) ** 2 + 64 * KIB
        return 64 * KIB


def obj_peak_bytes(file_size: int) -> int:
    """Measured (tracemalloc): parsing holds ~25-45 bytes per byte of OBJ text (token lists, index
    arrays, the triangulated mesh)."""
    return 48 * file_size + 64 * KIB
