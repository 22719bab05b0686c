"""OpenColorIO display transforms: load a config, list its choices, build and apply a processor.

Why a module of its own: the DisplayTransform node and the viewer's display/view menu must agree on
what a (config, display, view, look, colour space) names, and both list their choices from here.
Errors are `OcioError` one-liners that name the bad field and list the valid choices.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass

import numpy as np

DEFAULT_CONFIG = "ocio://default"  # OCIO's built-in ACES CG config
DEFAULT_COLORSPACE = "scene_linear"


class OcioError(ValueError):
    """A config cannot be loaded, or a display/view/look/colour space is not in it."""


def config_name(config: str = "") -> str:
    """The config a blank `config` means: $OCIO if set, else OCIO's built-in default."""
    return config or os.environ.get("OCIO", "") or DEFAULT_CONFIG


@functools.lru_cache(maxsize=8)
def _load(name: str, stamp: float):
    import PyOpenColorIO as ocio

    try:
        return ocio.Config.CreateFromFile(name)
    except Exception as exc:  # noqa: BLE001 - OCIO raises its own Exception type with the reason
        raise OcioError(f"cannot load OCIO config '{name}': {str(exc).splitlines()[0] if str(exc) else exc}") from None


def load_config(config: str = ""):
    """The `PyOpenColorIO.Config` for `config` (cached; a changed file on disk is reloaded)."""
    name = config_name(config)
    stamp = os.path.getmtime(name) if os.path.exists(name) else 0.0
    return _load(name, stamp)


@dataclass(frozen=True)
class Choices:
    """What a config offers: displays, views per display, looks, colour spaces (and roles)."""

    displays: tuple[str, ...]
    views: dict[str, tuple[str, ...]]
    looks: tuple[str, ...]
    colorspaces: tuple[str, ...]
    default_display: str
    default_views: dict[str, str]


def choices(config: str = "") -> Choices:
    cfg = load_config(config)
    displays = tuple(cfg.getDisplays())
    views = {d: tuple(cfg.getViews(d)) for d in displays}
    roles = tuple(name for name, _ in cfg.getRoles())
    spaces = tuple(cs.getName() for cs in cfg.getColorSpaces()) + roles
    return Choices(displays, views, tuple(cfg.getLookNames()), spaces, cfg.getDefaultDisplay(),
                   {d: cfg.getDefaultView(d) for d in displays})


def _pick(value: str, valid: tuple[str, ...], what: str) -> str:
    if value not in valid:
        raise OcioError(f"{what} {value!r} is not in the config; choose one of: {', '.join(valid)}")
    return value


@dataclass(frozen=True)
class Selection:
    """A resolved (config, colour space, display, view, look): blanks replaced by the config's defaults."""

    config: str
    colorspace: str
    display: str
    view: str
    look: str


def resolve(config: str = "", display: str = "", view: str = "", look: str = "",
            colorspace: str = DEFAULT_COLORSPACE) -> Selection:
    """Check every name against the config (errors list the valid choices); blanks get defaults."""
    ch = choices(config)
    cfg = load_config(config)
    if cfg.getColorSpace(colorspace or DEFAULT_COLORSPACE) is None:
        raise OcioError(f"colorspace {colorspace!r} is not in the config; choose one of: {', '.join(ch.colorspaces)}")
    d = _pick(display or ch.default_display, ch.displays, "display")
    v = _pick(view or ch.default_views[d], ch.views[d], f"view (of display '{d}')")
    lk = ",".join(_pick(x.strip(), ch.looks, "look") for x in look.split(",") if x.strip())
    return Selection(config_name(config), colorspace or DEFAULT_COLORSPACE, d, v, lk)


def processor(sel: Selection):
    """The OCIO processor of colour space -> (look override) -> display/view."""
    import PyOpenColorIO as ocio

    cfg = load_config(sel.config)
    dvt = ocio.DisplayViewTransform(src=sel.colorspace, display=sel.display, view=sel.view)
    try:
        if not sel.look:
            return cfg.getProcessor(dvt)
        pipe = ocio.LegacyViewingPipeline()
        pipe.setDisplayViewTransform(dvt)
        pipe.setLooksOverride(sel.look)
        pipe.setLooksOverrideEnabled(True)
        return pipe.getProcessor(cfg)
    except Exception as exc:  # noqa: BLE001
        raise OcioError(f"OCIO cannot build {sel.colorspace} -> {sel.display} / {sel.view}: {exc}") from None


#: pixels per thread task: OCIO's applyRGB releases the GIL, so row chunks run on all cores
CHUNK = 1 << 17


def apply(sel: Selection, rgb: np.ndarray, exact: bool = False, progress=None) -> np.ndarray:
    """Apply the transform to (..., 3) float data on the CPU; `exact` uses OCIO's unoptimised
    processor (the reference), else its default one (lookup-table approximations allowed).
    Large arrays are cut into chunks processed by a thread pool (per-pixel ops: same result);
    `progress(fraction)` is called as chunks finish (it may raise to cancel: pending chunks are
    dropped)."""
    import PyOpenColorIO as ocio

    proc = processor(sel)
    cpu = proc.getOptimizedCPUProcessor(ocio.OPTIMIZATION_NONE) if exact else proc.getDefaultCPUProcessor()
    out = np.array(rgb, dtype=np.float32, order="C", copy=True)
    flat = out.reshape(-1, 3)
    n = len(flat)
    workers = min(os.cpu_count() or 1, max(1, n // CHUNK))
    if workers <= 1:
        for i in range(0, n, CHUNK):
            cpu.applyRGB(flat[i:i + CHUNK])
            if progress is not None:
                progress(min(i + CHUNK, n) / n)
        return out
    from concurrent.futures import ThreadPoolExecutor

    pool = ThreadPoolExecutor(workers)
    try:
        futures = [pool.submit(cpu.applyRGB, flat[i:i + CHUNK]) for i in range(0, n, CHUNK)]
        for k, fut in enumerate(futures):
            fut.result()
            if progress is not None:
                progress((k + 1) / len(futures))
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    return out
