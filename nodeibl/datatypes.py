"""Values that flow along edges, and their safe (pickle-free) serialisation.

Every port type is a frozen dataclass registered with `@datatype(name)`. Serialisation walks the
dataclass fields: numpy arrays go to an `.npz`, everything else to JSON. Decoding can only build
registered dataclasses, so reading a cache entry never executes code.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .color import as_rgb, is_display_meta
from .deferred import DeferredLevels

_TYPES: dict[str, type] = {}
_COLORS: dict[str, str] = {}

ANY = "any"


def datatype(name: str, color: str = "#a0a0a0"):
    """Register a dataclass as the port type `name` (colour is used by the editor)."""

    def wrap(cls: type) -> type:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"{cls.__name__} must be a dataclass")
        if name in _TYPES and _TYPES[name] is not cls:
            raise ValueError(f"port type '{name}' registered twice")
        cls.type_name = name  # type: ignore[attr-defined]
        _TYPES[name] = cls
        _COLORS[name] = color
        return cls

    return wrap


def type_color(name: str) -> str:
    return _COLORS.get(name, "#a0a0a0")


def is_known_type(name: str) -> bool:
    return name in _TYPES or name == ANY


def compatible(src: str, dst: str) -> bool:
    """Can an output of type `src` feed an input of type `dst`?"""
    return src == dst or dst == ANY


def type_of(value: Any) -> str:
    name = getattr(type(value), "type_name", None)
    if name is None:
        raise TypeError(f"{type(value).__name__} is not a registered port value")
    return name


# --------------------------------------------------------------------------------------------- values


def _f32(a: Any) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float32)


@datatype("image", color="#d9a13b")
@dataclass(frozen=True, eq=False)
class Image:
    """A float32 linear image, (height, width, channels), channels 1..4, row 0 at the top."""

    pixels: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        p = self.pixels
        if p.ndim == 2:
            p = p[:, :, None]
        if p.ndim != 3 or not 1 <= p.shape[2] <= 4:
            raise ValueError(f"image pixels must be (H, W, C<=4), got shape {self.pixels.shape}")
        object.__setattr__(self, "pixels", _f32(p))

    @property
    def height(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def width(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[2])

    @property
    def rgb(self) -> np.ndarray:
        """The first three channels (grey images are broadcast to RGB)."""
        return as_rgb(self.pixels)

    @property
    def display_referred(self) -> bool:
        """True for tone-mapped / display-encoded pixels: shown and written without another curve."""
        return is_display_meta(self.meta)


@datatype("cube", color="#4aa3df")
@dataclass(frozen=True, eq=False)
class Cube:
    """A float32 cubemap (6, N, N, C) in OpenGL face order +X,-X,+Y,-Y,+Z,-Z (docs/conventions.md).

    `mips` holds optional extra levels (N/2, N/4, ...) of a prefiltered chain; `roughness` then gives
    the GGX roughness of every level, level 0 (= `faces`) included. `mips` may be a `DeferredLevels`
    (computed on first read): `level_count`, `level_size` and `level` read a chain without computing
    the levels nobody reads.
    """

    faces: np.ndarray
    mips: tuple = ()
    roughness: tuple = ()
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        f = self.faces
        if f.ndim != 4 or f.shape[0] != 6 or f.shape[1] != f.shape[2] or not 1 <= f.shape[3] <= 4:
            raise ValueError(f"cube faces must be (6, N, N, C), got shape {f.shape}")
        object.__setattr__(self, "faces", _f32(f))
        if not isinstance(self.mips, DeferredLevels):
            object.__setattr__(self, "mips", tuple(_f32(m) for m in self.mips))
        object.__setattr__(self, "roughness", tuple(float(r) for r in self.roughness))
        if self.roughness and len(self.roughness) != 1 + len(self.mips):
            raise ValueError("cube roughness needs one value per level (faces + mips)")

    @property
    def size(self) -> int:
        return int(self.faces.shape[1])

    @property
    def levels(self) -> list[np.ndarray]:
        """Every level, `faces` first (computes deferred mips)."""
        return [self.faces, *self.mips]

    @property
    def level_count(self) -> int:
        return 1 + len(self.mips)

    def level(self, i: int) -> np.ndarray:
        """Level i (0 = `faces`), computing only that one where the mips are deferred."""
        return self.faces if i == 0 else self.mips[i - 1]

    def level_size(self, i: int) -> int:
        """Face size of level i, without computing it."""
        if i == 0:
            return self.size
        m = self.mips
        return int(m.shapes[i - 1][1]) if isinstance(m, DeferredLevels) else int(m[i - 1].shape[1])


@datatype("sh", color="#9b59b6")
@dataclass(frozen=True, eq=False)
class SH:
    """Order-2 real spherical-harmonic coefficients L_lm of radiance, (9, 3), Ramamoorthi-Hanrahan order."""

    coefficients: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        c = np.asarray(self.coefficients, dtype=np.float64)
        if c.shape != (9, 3):
            raise ValueError(f"SH coefficients must be (9, 3), got {c.shape}")
        object.__setattr__(self, "coefficients", c)


@datatype("lights", color="#f1c40f")
@dataclass(frozen=True, eq=False)
class Lights:
    """Directional lights sampled from a probe: unit directions (K,3), colours Σ L·dω (K,3),
    probe pixel of each light (K,2) and the probe region it stands for (K,4: x0, y0, x1, y1)."""

    directions: np.ndarray
    colors: np.ndarray
    pixels: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    regions: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        d = np.asarray(self.directions, dtype=np.float64).reshape(-1, 3)
        c = np.asarray(self.colors, dtype=np.float64).reshape(-1, 3)
        if len(d) != len(c):
            raise ValueError("lights need as many colours as directions")
        px = np.asarray(self.pixels, dtype=np.float64).reshape(-1, 2)
        rg = np.asarray(self.regions, dtype=np.float64).reshape(-1, 4)
        if len(px) == 0:
            px = np.zeros((len(d), 2))
        if len(rg) == 0:
            rg = np.zeros((len(d), 4))
        object.__setattr__(self, "directions", d)
        object.__setattr__(self, "colors", c)
        object.__setattr__(self, "pixels", px)
        object.__setattr__(self, "regions", rg)

    def __len__(self) -> int:
        return len(self.directions)

    def to_json(self) -> list[dict]:
        return [
            {
                "direction": [float(v) for v in d],
                "color": [float(v) for v in c],
                "pixel": [float(v) for v in p],
                "region": [int(v) for v in r],
            }
            for d, c, p, r in zip(self.directions, self.colors, self.pixels, self.regions, strict=True)
        ]


@datatype("mesh", color="#2ecc71")
@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh: positions (V,3), unit normals (V,3), uvs (V,2) float32; indices (F,3) uint32."""

    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray
    indices: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "positions", _f32(self.positions).reshape(-1, 3))
        object.__setattr__(self, "normals", _f32(self.normals).reshape(-1, 3))
        object.__setattr__(self, "uvs", _f32(self.uvs).reshape(-1, 2))
        idx = np.ascontiguousarray(self.indices, dtype=np.uint32).reshape(-1, 3)
        object.__setattr__(self, "indices", idx)
        n = len(self.positions)
        if len(self.normals) != n or len(self.uvs) != n:
            raise ValueError("mesh positions, normals and uvs must have the same length")
        if idx.size and int(idx.max()) >= n:
            raise ValueError("mesh index out of range")

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3): min and max corner."""
        if len(self.positions) == 0:
            return np.zeros((2, 3), np.float32)
        return np.stack([self.positions.min(axis=0), self.positions.max(axis=0)])


# ------------------------------------------------------------------------------------ serialisation


def value_nbytes(value: Any) -> int:
    """Approximate memory held by a value (the arrays dominate)."""
    total = 0

    def walk(v: Any) -> None:
        nonlocal total
        if isinstance(v, (np.ndarray, DeferredLevels)):
            total += v.nbytes  # deferred levels: their size once computed
        elif dataclasses.is_dataclass(v) and not isinstance(v, type):
            for f in dataclasses.fields(v):
                walk(getattr(v, f.name))
        elif isinstance(v, (list, tuple)):
            for x in v:
                walk(x)
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)
        else:
            total += 8

    walk(value)
    return total


def encode(value: Any, arrays: dict[str, np.ndarray]) -> Any:
    """Turn a value into JSON-able data, moving arrays into `arrays` (referenced by key)."""
    if isinstance(value, np.ndarray):
        key = f"a{len(arrays)}"
        arrays[key] = value
        return {"__array__": key}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        name = getattr(type(value), "type_name", None)
        if name is None or _TYPES.get(name) is not type(value):
            raise TypeError(f"cannot serialise unregistered dataclass {type(value).__name__}")
        return {
            "__type__": name,
            "fields": {f.name: encode(getattr(value, f.name), arrays) for f in dataclasses.fields(value)},
        }
    if isinstance(value, DeferredLevels):
        value = tuple(value)  # a cache entry holds the levels themselves
    if isinstance(value, tuple):
        return {"__tuple__": [encode(v, arrays) for v in value]}
    if isinstance(value, list):
        return [encode(v, arrays) for v in value]
    if isinstance(value, dict):
        if not all(isinstance(k, str) for k in value):
            raise TypeError("only str-keyed dicts can be serialised")
        return {"__dict__": {k: encode(v, arrays) for k, v in value.items()}}
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"cannot serialise {type(value).__name__}")


def decode(data: Any, arrays: Any) -> Any:
    """Inverse of `encode`; builds only registered dataclasses."""
    if isinstance(data, list):
        return [decode(v, arrays) for v in data]
    if isinstance(data, dict):
        if "__array__" in data:
            return np.asarray(arrays[data["__array__"]])
        if "__tuple__" in data:
            return tuple(decode(v, arrays) for v in data["__tuple__"])
        if "__dict__" in data:
            return {k: decode(v, arrays) for k, v in data["__dict__"].items()}
        if "__type__" in data:
            cls = _TYPES.get(data["__type__"])
            if cls is None:
                raise ValueError(f"unknown value type '{data['__type__']}' in cache entry")
            return cls(**{k: decode(v, arrays) for k, v in data["fields"].items()})
        raise ValueError("malformed serialised value")
    return data



@datatype("object", color="#e67e22")
@dataclass(frozen=True, eq=False)
class Object:
    """A drawable: a mesh with a material (shader name + params) and the maps it is lit by.

    `material` holds JSON-able params (albedo, eta, ...); `specular` is the environment seen in
    reflections/refractions, `diffuse` the irradiance cube (E/pi), `prefiltered` a GGX mip chain.
    """

    mesh: Mesh
    shader: str
    material: dict = field(default_factory=dict)
    specular: Cube | None = None
    diffuse: Cube | None = None
    prefiltered: Cube | None = None
    lights: Lights | None = None
    meta: dict = field(default_factory=dict)


@datatype("curve", color="#e84393")
@dataclass(frozen=True, eq=False)
class Curve:
    """A sampled function per channel, y (K, C) at x (K,) ascending (e.g. a camera response); plottable.

    `meta` may name the axes (`x_label`, `y_label`) and say what the curve is (`kind`)."""

    x: np.ndarray
    y: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        x = np.ascontiguousarray(self.x, dtype=np.float64).reshape(-1)
        y = np.ascontiguousarray(self.y, dtype=np.float64)
        if y.ndim == 1:
            y = y[:, None]
        if y.ndim != 2 or y.shape[0] != x.size or x.size < 2:
            raise ValueError(f"curve needs y (K, C) for x (K,), K >= 2; got x {x.shape}, y {y.shape}")
        if np.any(np.diff(x) <= 0):
            raise ValueError("curve x must be strictly ascending")
        object.__setattr__(self, "x", x)
        object.__setattr__(self, "y", y)

    def __call__(self, x: np.ndarray, channel: int = 0) -> np.ndarray:
        """Linear interpolation of one channel (clamped at the ends)."""
        return np.interp(np.asarray(x, np.float64), self.x, self.y[:, channel])
