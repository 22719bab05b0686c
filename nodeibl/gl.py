"""The engine's GL context service and the package's shader library.

One standalone moderngl context per evaluating thread (EGL when headless; moderngl contexts are
bound to the thread that made them current), created lazily so graphs without GL nodes never
touch GL. Shaders are read only from the installed `nodeibl.shaders` package: a name is a bare
file name, never a path, so nothing outside the package is ever compiled.
"""

from __future__ import annotations

import os
import re
import threading
from importlib import resources

import moderngl

from .errors import NodeiblError

_SHADER_NAME = re.compile(r"^[A-Za-z0-9_]+\.(glsl|vert|frag|comp|geom)$")
_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$', re.MULTILINE)
_local = threading.local()
_source_cache: dict[str, str] = {}
_lock = threading.Lock()

GLSL_VERSION = "#version 430 core\n"


class GLUnavailable(NodeiblError):
    """No OpenGL 4.3 context could be created (no EGL / driver)."""


def gl_context() -> moderngl.Context:
    """This thread's engine context, created on first use (OpenGL >= 4.3 core, compute shaders)."""
    ctx = getattr(_local, "ctx", None)
    if ctx is None:
        backend = os.environ.get("NODEIBL_GL_BACKEND", "egl")
        try:
            ctx = moderngl.create_standalone_context(require=430, backend=backend)
        except Exception as exc:  # noqa: BLE001 - the driver's message is what the user needs
            raise GLUnavailable(f"cannot create an OpenGL 4.3 context (backend={backend}): {exc}") from exc
        _local.ctx = ctx
        _local.programs = {}
    return ctx


def shader_source(name: str) -> str:
    """Text of a shader in the package, with `#include "file.glsl"` expanded (once per file)."""
    with _lock:
        if name in _source_cache:
            return _source_cache[name]
    text = _expand(name, ())
    with _lock:
        _source_cache[name] = text
    return text


def _read(name: str) -> str:
    if not _SHADER_NAME.match(name):
        raise NodeiblError(f"shader name '{name}' is not a bare .glsl/.vert/.frag/.comp file name")
    try:
        return resources.files("nodeibl.shaders").joinpath(name).read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise NodeiblError(f"shader '{name}' is not in the nodeibl.shaders package") from exc


def _expand(name: str, stack: tuple[str, ...]) -> str:
    if name in stack:
        raise NodeiblError(f"shader include cycle: {' -> '.join((*stack, name))}")
    text = _read(name)
    return _INCLUDE.sub(lambda m: _expand(m.group(1), (*stack, name)), text)


def _with_header(source: str, defines: dict[str, object] | None) -> str:
    lines = [GLSL_VERSION]
    for key, value in sorted((defines or {}).items()):
        lines.append(f"#define {key} {value}\n")
    return "".join(lines) + source


def program(vertex: str, fragment: str, defines: dict[str, object] | None = None) -> moderngl.Program:
    """A cached render program from package shader files (the files omit `#version`)."""
    ctx = gl_context()
    key = ("render", vertex, fragment, tuple(sorted((defines or {}).items())))
    progs = _local.programs
    if key not in progs:
        progs[key] = ctx.program(
            vertex_shader=_with_header(shader_source(vertex), defines),
            fragment_shader=_with_header(shader_source(fragment), defines),
        )
    return progs[key]


def compute_shader(name: str, defines: dict[str, object] | None = None) -> moderngl.ComputeShader:
    """A cached compute program from a package shader file (the file omits `#version`)."""
    ctx = gl_context()
    key = ("compute", name, tuple(sorted((defines or {}).items())))
    progs = _local.programs
    if key not in progs:
        progs[key] = ctx.compute_shader(_with_header(shader_source(name), defines))
    return progs[key]


def fullscreen_quad(prog: moderngl.Program) -> moderngl.VertexArray:
    """A vertex array drawing one screen-covering triangle (attribute-less; uses gl_VertexID)."""
    ctx = gl_context()
    key = ("quad", id(prog))
    progs = _local.programs
    if key not in progs:
        progs[key] = ctx.vertex_array(prog, [])
    return progs[key]
