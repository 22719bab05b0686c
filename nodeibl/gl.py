"""The engine's GL context service and the package's shader library.

One standalone moderngl context per evaluating thread (EGL when headless; moderngl contexts are
bound to the thread that made them current), created lazily so graphs without GL nodes never
touch GL. Shaders are read only from the installed `nodeibl.shaders` package: a name is a bare
file name, never a path, so nothing outside the package is ever compiled.
"""

from __future__ import annotations

import ctypes
import os
import re
import threading
from importlib import resources

import moderngl
import numpy as np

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


# GL enums for `texture_cube_levels` (moderngl has no call that allocates a cube's mip levels)
_GL_TEXTURE0 = 0x84C0
_GL_TEXTURE_CUBE_MAP = 0x8513
_GL_TEXTURE_CUBE_MAP_POSITIVE_X = 0x8515
_GL_TEXTURE_MAX_LEVEL = 0x813D
_GL_RGBA32F = 0x8814
_GL_RGB = 0x1907
_GL_FLOAT = 0x1406
_GL_UNPACK_ALIGNMENT = 0x0CF5
_GL_PIXEL_UNPACK_BUFFER = 0x88EC
_GL_NO_ERROR = 0


def _gl_functions(ctx: moderngl.Context) -> dict[str, ctypes._CFuncPtr] | None:
    """The few raw GL entry points `texture_cube_levels` calls, from the context's own loader (the
    same driver moderngl uses); None where the backend has no loader."""
    progs = _local.__dict__.setdefault("programs", {})
    key = ("gl-functions", id(ctx))
    if key not in progs:
        void, u32, i32, ptr = None, ctypes.c_uint32, ctypes.c_int32, ctypes.c_void_p
        sigs = {
            "glActiveTexture": (void, u32), "glBindTexture": (void, u32, u32),
            "glBindBuffer": (void, u32, u32), "glPixelStorei": (void, u32, i32),
            "glTexParameteri": (void, u32, u32, i32), "glGetError": (u32,),
            "glTexImage2D": (void, u32, i32, i32, i32, i32, i32, u32, u32, ptr),
        }
        funcs: dict[str, ctypes._CFuncPtr] | None = {}
        try:
            load = ctx.mglo._context.load
            for name, (res, *args) in sigs.items():
                addr = load(name)
                if not addr:
                    raise AttributeError(name)
                funcs[name] = ctypes.CFUNCTYPE(res, *args)(addr)
        except (AttributeError, TypeError):
            funcs = None
        progs[key] = funcs
    return progs[key]


def texture_cube_levels(levels: list[np.ndarray]) -> moderngl.TextureCube | None:
    """An RGBA32F cube texture (this thread's context) holding `levels` (each (6, m, m, 3) float32,
    m halving from N to 1) as its mip levels, or None when raw GL calls are not available or the
    driver refuses them (callers then allocate with `build_mipmaps` and write the levels themselves).

    Why raw glTexImage2D: moderngl writes only level 0 of a cube, and allocating the others with
    `build_mipmaps` costs ~90 ms the first time in a process on llvmpipe (Mesa compiles its
    mipmap-generation blit), more than uploading a 512^2 chain. Faces are rows t, columns s, as
    `TextureCube.write` takes them; alpha reads 1."""
    ctx = gl_context()
    gl = _gl_functions(ctx)
    if gl is None:
        return None
    n = levels[0].shape[1]
    tex = ctx.texture_cube((n, n), 4, dtype="f4")
    try:
        gl["glGetError"]()  # clear a stale error, so the check below is ours
        gl["glActiveTexture"](_GL_TEXTURE0 + ctx.default_texture_unit)  # the unit moderngl writes through
        gl["glBindTexture"](_GL_TEXTURE_CUBE_MAP, tex.glo)
        gl["glBindBuffer"](_GL_PIXEL_UNPACK_BUFFER, 0)
        gl["glPixelStorei"](_GL_UNPACK_ALIGNMENT, 4)
        for level, faces in enumerate(levels):
            m = faces.shape[1]
            data = np.ascontiguousarray(faces, dtype=np.float32)
            for f in range(6):
                gl["glTexImage2D"](_GL_TEXTURE_CUBE_MAP_POSITIVE_X + f, level, _GL_RGBA32F, m, m, 0, _GL_RGB,
                                   _GL_FLOAT, data[f].ctypes.data)
        gl["glTexParameteri"](_GL_TEXTURE_CUBE_MAP, _GL_TEXTURE_MAX_LEVEL, len(levels) - 1)
    except BaseException:
        tex.release()
        raise
    if gl["glGetError"]() != _GL_NO_ERROR:  # a driver that refuses these uploads: the caller's fallback
        tex.release()
        return None
    return tex
