"""Meshes that broke the code once (tests/data/README.md), one test named after each bug."""

from __future__ import annotations

import numpy as np
from conftest import DATA
from mesh_checks import check_atlas, min_angles

from baker.pipeline.load import load_mesh
from baker.pipeline.unwrap import unwrap
from sim import CrackMesh, SimParams, UniformShrinkage, primitives, simulate


def test_xatlas_crashed_on_a_perfectly_symmetric_icosphere():
    m = load_mesh(DATA / "icosphere_symmetric.obj")
    assert m.n_faces == 320 and m.repairs["welded_vertices"] == 0
    atlas = unwrap(m.positions, m.faces, resolution=512, padding_px=3)
    check_atlas(atlas, m.positions, m.faces)


def _relax_steps(positions, faces, condition_input: bool) -> int:
    """Relaxation steps of a fixed simulated time: inversely proportional to Δt (§4.1)."""
    mesh = CrackMesh(positions, faces, condition_input=condition_input)
    res = simulate(mesh, SimParams(relax_time_initial=2.0, max_events=0),
                   [UniformShrinkage(0.5)], seed=1)
    return res.n_relax_steps


def test_an_input_sliver_shrank_the_time_step():
    m = load_mesh(DATA / "plane_sliver.obj")
    assert 0.05 < min_angles(m.positions, m.faces).min() < 0.15, "the sliver is in the file"
    ref_pos, ref_faces = primitives.plane(10, jitter=0.0)
    reference = _relax_steps(ref_pos, ref_faces, False)
    # the bug, as the paper's conditioning leaves it (only faces made by cracking)
    assert _relax_steps(m.positions, m.faces, False) > 20 * reference
    # the fix the baker uses (CrackMesh(condition_input=True), baker.pipeline.simulate)
    assert _relax_steps(m.positions, m.faces, True) <= 1.25 * reference
    assert np.isfinite(m.positions).all()
