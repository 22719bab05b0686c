"""Write a port value to a file; the writer is chosen by the value's type and the extension.

images -> .png/.jpg (8-bit sRGB) or .hdr/.exr (float); cubes -> .hdr/.exr as a vertical cross
(or .png, tone-clamped) or .ktx2 cube maps with their mips; SH coefficients, light lists and curves
-> .json. All writes are atomic.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from .datatypes import SH, Cube, Curve, Image, Lights, type_of
from .errors import InputError, Problem
from .io.atomic import atomic_write_text
from .io.images import write_image
from .io.jsonio import data_dumps


def write_value(value: Any, path: str | Path, exposure: float = 0.0) -> Path:
    path = Path(path)
    ext = path.suffix.lower()
    if isinstance(value, Image):
        return write_image(path, value.pixels, exposure, is_display_referred(value))
    if isinstance(value, Cube):
        from .algo.layouts import cube_to_cells

        if ext == ".ktx2":  # a KTX2 cube map with the mip chain (nodeibl/io/ktx2.py)
            from .io.ktx2 import write_cube

            return write_cube(path, value)

        return write_image(path, cube_to_cells(value.faces, "vertical_cross"), exposure)
    if isinstance(value, SH):
        _need_json(path, "SH coefficients")
        from .algo.sh import sh_to_json

        atomic_write_text(path, data_dumps(sh_to_json(value), str(path)) + "\n")
        return path
    if isinstance(value, Lights):
        _need_json(path, "lights")
        atomic_write_text(path, data_dumps(value.to_json(), str(path)) + "\n")
        return path
    if isinstance(value, Curve):
        _need_json(path, "curves")
        doc = {"x": value.x.tolist(), "y": value.y.tolist(), **{k: v for k, v in value.meta.items()
                                                                 if isinstance(v, (str, int, float))}}
        atomic_write_text(path, data_dumps(doc, str(path), indent=None) + "\n")
        return path
    raise InputError(f"{path}: no file writer for '{type_of(value)}' values (ext '{ext}'); "
                     "pick another output with --node ID.PORT")


def is_display_referred(image: Image) -> bool:
    """True for tone-mapped / display-encoded images (shown and written without another sRGB curve)."""
    return image.display_referred


def _need_json(path: Path, what: str) -> None:
    if path.suffix.lower() != ".json":
        raise InputError(f"{path}: {what} are written as .json")


def save_paths(graph: Any) -> list[tuple[str, str, Path]]:
    """(node id, param, resolved target) of every output path param (Save's `path`) of unmuted nodes."""
    from .io.paths import resolve_param_path

    out = []
    for node in graph.nodes.values():
        if node.mute:
            continue
        params = node.effective_params()
        for spec in node.cls.params:
            if spec.kind == "path" and spec.output and params.get(spec.name):
                out.append((node.id, spec.name, resolve_param_path(graph.base_dir, params[spec.name])))
    return out


def write_report(graph: Any, allowed: list[str]) -> tuple[list[Problem], list[Problem]]:
    """(writes the policy refuses, writes outside the graph's folder it allows) of the graph's Save
    paths, given the extra `allowed` folders. The editor can use it to ask before an explicit Write."""
    from .io.paths import WritePolicy, is_under

    policy = WritePolicy(graph.base_dir, allowed)
    refused, outside = [], []
    for nid, pname, target in save_paths(graph):
        where = f"node '{nid}' ({graph.nodes[nid].type}) param '{pname}'"
        if not policy.allows(target):
            refused.append(Problem(where, f"writes {target}, outside the graph's folder: refused unless "
                                          f"run with --allow-write {target.parent}"))
        elif not is_under(target, policy.graph_dir):
            outside.append(Problem(where, f"writes {target}, outside the graph's folder (allowed here)"))
    return refused, outside
