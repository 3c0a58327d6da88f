"""Shared test fixtures and helpers (imported by the tests as ``conftest``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from baker.pipeline import raster

#: The repository root.
REPO = Path(__file__).resolve().parents[1]
#: Real meshes made elsewhere (../shared/meshes, see its README); absent in a fresh clone.
MESHES = REPO.parent / "shared" / "meshes"
#: Meshes that broke the code once, each with a test named after the bug (tests/data/README.md).
DATA = REPO / "tests" / "data"


def egl_or_skip():
    """The process's EGL context, or skip the test with the message saying what to install."""
    try:
        return raster.gl_context()
    except raster.EGLUnavailable as exc:  # pragma: no cover - depends on the machine
        pytest.skip(str(exc))


def shared_mesh(name: str) -> Path:
    """``../shared/meshes/<name>``, or skip the test when the folder is absent."""
    path = MESHES / name
    if not path.exists():
        pytest.skip(f"{path} is absent (../shared/meshes is not in a fresh clone)")
    return path


@pytest.fixture(scope="session")
def gl():
    """A real moderngl EGL context (skips when none can be made)."""
    return egl_or_skip()


@pytest.fixture(scope="session")
def meshes() -> Path:
    """The ../shared/meshes folder (skips when absent)."""
    if not MESHES.is_dir():
        pytest.skip(f"test meshes not found at {MESHES} (../shared/meshes is not in a fresh clone)")
    return MESHES


def mud_passes():
    """One pass of uniform-shrinkage mud (the paper's Fig. 11 material)."""
    from baker.pipeline.settings import Pass
    from sim import SimParams, UniformShrinkage

    return [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]


@pytest.fixture(scope="session")
def tile_bake(gl):
    """A small real bake of an open 1 × 1 tile (free boundaries), 128², in memory."""
    from baker.pipeline.bake import bake
    from baker.pipeline.load import load_mesh_arrays
    from baker.pipeline.settings import BakeSettings
    from sim import primitives

    pos, faces = primitives.plane(8, jitter=0.0)
    s = BakeSettings(resolution=128, supersample=2, sim_triangles=3000, output_faces=None)
    return bake(load_mesh_arrays(pos, faces, name="tile"), passes=mud_passes(), settings=s,
                seed=4)
