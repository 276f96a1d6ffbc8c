"""Fixtures for rendering tests: skip (saying why) when no offscreen OpenGL context exists."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def gl_context() -> None:
    from synth_render.render import context_available

    ok, why = context_available()
    if not ok:
        pytest.skip(f"no offscreen OpenGL context: {why}")
