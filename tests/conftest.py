"""Shared test fixtures."""

from __future__ import annotations

import pytest

from baker import raster


def egl_or_skip():
    """The process's EGL context, or skip the test with the message saying what to install."""
    try:
        return raster.gl_context()
    except raster.EGLUnavailable as exc:  # pragma: no cover - depends on the machine
        pytest.skip(str(exc))


@pytest.fixture(scope="session")
def gl():
    """A real moderngl EGL context (skips when none can be made)."""
    return egl_or_skip()
