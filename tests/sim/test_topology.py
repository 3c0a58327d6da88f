"""The vectorised input topology (sim.topology) equals the face-by-face scan it replaced."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sim import FIXED, FREE, CrackMesh, periodic, primitives
from sim.topology import initial_topology


def scan(fcs, N, fixed=None):
    """The reference: faces f = 0, 1, …, corners k = 0, 1, 2, appended one by one."""
    vf = [[] for _ in range(N)]
    ef: dict[tuple[int, int], list[int]] = {}
    for f in range(fcs.shape[0]):
        for k in range(3):
            vf[fcs[f, k]].append(f)
            a, b = int(fcs[f, k]), int(fcs[f, (k + 1) % 3])
            ef.setdefault((min(a, b), max(a, b)), []).append(f)
    flags = np.zeros(N, np.uint8)
    fm = np.zeros(N, bool) if fixed is None else fixed
    for key, fl in ef.items():
        if len(fl) == 1:
            for v in key:
                flags[v] |= FIXED if fm[v] else FREE
    return vf, ef, flags


@settings(deadline=None, max_examples=30)
@given(st.sampled_from(["plane", "cylinder", "sphere", "tile"]), st.integers(0, 10_000))
def test_same_lists_same_map_same_order_same_flags(kind, seed):
    rng = np.random.default_rng(seed)
    if kind == "plane":
        pos, fcs = primitives.plane(int(rng.integers(2, 12)), rng=seed)
    elif kind == "cylinder":
        pos, fcs = primitives.cylinder(int(rng.integers(4, 12)), int(rng.integers(2, 8)), rng=seed)
    elif kind == "sphere":
        pos, fcs = primitives.icosphere(int(rng.integers(0, 3)))
    else:
        S = periodic.periodic_mesh((1.0, 0.8), 0.075, seed=seed)
        pos, fcs = S.positions, S.faces
    perm = rng.permutation(fcs.shape[0])  # any face order
    fcs = np.asarray(fcs)[perm]
    fixed = rng.random(pos.shape[0]) < 0.3
    m = CrackMesh(pos, fcs, fixed=fixed, period=(1.0, 0.8) if kind == "tile" else None)
    vf, ef, flags = scan(fcs, pos.shape[0], fixed)
    assert m.vf == vf
    assert list(m.edge_faces.items()) == list(ef.items())
    assert all(type(k[0]) is int and type(k[1]) is int for k in m.edge_faces)
    np.testing.assert_array_equal(m.flags, flags)


def test_first_offending_edge_is_reported():
    pos, fcs = primitives.plane(4, rng=1)
    with pytest.raises(ValueError, match=r"edge \(1, 6\) has 3 faces"):
        initial_topology(np.vstack([fcs, fcs[2:3][:, [1, 0, 2]]]), pos.shape[0])
    flipped = np.vstack([fcs[:7], fcs[7:8][:, [0, 2, 1]], fcs[8:]])
    with pytest.raises(ValueError, match=r"faces 6 and 7 traverse edge \(4, 8\) the same way"):
        initial_topology(flipped, pos.shape[0])
    # both kinds: the one met first in the map's order wins (as the scan did)
    both = np.vstack([flipped, fcs[20:21][:, [1, 0, 2]]])
    with pytest.raises(ValueError, match="traverse edge"):
        initial_topology(both, pos.shape[0])
