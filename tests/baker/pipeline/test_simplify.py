"""Simplification of the output mesh L (baker.pipeline.simplify).

Real meshes come from ../shared/meshes (see its README); tests that need them skip when
that folder is absent (a fresh clone).
"""

from __future__ import annotations

import numpy as np
import pytest
from mesh_checks import min_angles

from baker.pipeline.load import load_mesh
from baker.pipeline.simplify import simplify
from sim.primitives import icosphere


def test_simplify_fandisk(meshes):
    m = load_mesh(meshes / "fandisk.obj")
    p1, f1 = simplify(m.positions, m.faces, target_faces=1000)
    p2, f2 = simplify(m.positions, m.faces, target_faces=1000)
    np.testing.assert_array_equal(p1, p2)  # deterministic
    np.testing.assert_array_equal(f1, f2)
    assert p1.dtype == np.float64 and f1.dtype == np.int64
    assert 900 <= f1.shape[0] <= 1100
    assert np.unique(f1).size == p1.shape[0]  # no unused vertices
    assert np.all(min_angles(p1, f1) > 0)  # no degenerate faces
    _, f3 = simplify(m.positions, m.faces, ratio=0.5)
    assert abs(f3.shape[0] - 2875) <= 100
    p4, f4 = simplify(m.positions, m.faces, target_faces=10_000)  # already small enough
    np.testing.assert_array_equal(p4, m.positions)
    np.testing.assert_array_equal(f4, m.faces)


def test_simplify_arguments():
    p, f = icosphere(2)
    for kw in ({}, {"target_faces": 100, "ratio": 0.5}, {"ratio": 0.0}, {"ratio": 1.5},
               {"target_faces": 2}, {"target_faces": 10.5}):
        with pytest.raises(ValueError):
            simplify(p, f, **kw)
    _, f2 = simplify(p, f, target_faces=80)
    assert 60 <= f2.shape[0] <= 100
