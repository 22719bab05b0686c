"""Mesh shapes by name: the one place that knows which generator or reader builds each `Mesh` shape."""

from __future__ import annotations

from ..datatypes import Mesh
from . import obj, primitives, teapot

SHAPES = ("sphere", "cube", "torus", "plane", "dodecahedron", "icosahedron", "teapot", "obj")


def make(shape: str, subdivisions: int = 16, path: str | None = None, progress=None) -> Mesh:
    """The mesh for a `shape` name (SHAPES); `subdivisions` matters for sphere, torus and teapot,
    `path` for obj. Cube, plane and the polyhedra are exact at any resolution and ignore it."""
    if shape == "obj":
        if not path:
            raise ValueError("shape 'obj' needs a path to an OBJ file")
        return obj.load_obj(path, progress=progress)
    builders = {
        "sphere": lambda: primitives.sphere(subdivisions),
        "torus": lambda: primitives.torus(subdivisions),
        "teapot": lambda: teapot.teapot(subdivisions, progress=progress),
        "cube": primitives.cube,
        "plane": primitives.plane,
        "dodecahedron": primitives.dodecahedron,
        "icosahedron": primitives.icosahedron,
    }
    if shape not in builders:
        raise ValueError(f"unknown mesh shape {shape!r}; expected one of {', '.join(SHAPES)}")
    return builders[shape]()
