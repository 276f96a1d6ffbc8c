"""Shared fixtures: the real data folder beside the checkout, and a seeded generator."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    """The real test data folder beside the checkout; the test skips (saying why) when absent."""
    if not SHARED_DATA.is_dir():
        pytest.skip(f"real test data not found at {SHARED_DATA} (it lives beside the checkout)")
    return SHARED_DATA


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20041406)


@pytest.fixture(scope="session")
def gl_context() -> None:
    """Skip (saying why) a rendering test where no offscreen OpenGL context exists."""
    from synth_render.render import context_available

    ok, why = context_available()
    if not ok:
        pytest.skip(f"no offscreen OpenGL context: {why}")
