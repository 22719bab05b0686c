"""Shared fixtures: the bundled probes and meshes (copies of ../shared/data, see graphs/CREDITS.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PROBES = REPO / "graphs" / "probes"
MODELS = REPO / "graphs" / "models"
LATLONG_PROBES = ["ennis", "grace", "pisa", "uffizi", "wells"]


@pytest.fixture
def probes_dir() -> Path:
    return PROBES


@pytest.fixture
def models_dir() -> Path:
    return MODELS


@pytest.fixture(scope="module")
def gl():
    """The engine's headless moderngl context (EGL/llvmpipe here)."""
    from nodeibl.gl import gl_context

    return gl_context()
