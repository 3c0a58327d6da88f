"""Mesh invariants checked after every crack event in the tests (§4.3 robustness).

:func:`validate` raises ``AssertionError`` naming the first broken invariant:

* every edge has at most two faces, traversed in opposite directions (manifold and
  consistently oriented), and the edge map agrees with the face array;
* every face made or changed by cracking has area ≥ ``AREA_FLOOR`` (1e-3) × the mean
  input area (crack insertion guarantees ``min_area_fraction``, 0.02 by default);
* corner barycentric coordinates lie in their parameter face (≥ −1e-9) and sum to 1
  (± 1e-9), and — when the mesh lies on its parameter mesh — reproduce the corner's
  position within 1e-9 × the mesh size (modulo the period on a periodic domain, where
  corners of faces crossing the cell's diagonal or border may reach slightly outside
  their parameter triangle: :mod:`sim.periodic`);
* stress is finite; vertex → face lists match the faces;
* every crack edge separates two faces with distinct vertices (a real free boundary).
"""

from __future__ import annotations

import math

import numpy as np

from .mesh import AREA_FLOOR, BARY_TOL, POS_TOL, CrackMesh
from .periodic import min_image, unwrapped_face_corners


def validate(mesh: CrackMesh) -> None:
    faces = mesh.faces
    M, N = faces.shape[0], mesh.n_vertices
    assert faces.min() >= 0 and faces.max() < N, "face index out of range"
    assert np.all(faces[:, 0] != faces[:, 1]) and np.all(faces[:, 1] != faces[:, 2]) \
        and np.all(faces[:, 0] != faces[:, 2]), "face with a repeated vertex"
    # manifold + orientation, from the face array itself (actual vertex pairs)
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    assert np.unique(he, axis=0).shape[0] == he.shape[0], \
        "two faces traverse an edge in the same direction (orientation or > 2 faces)"
    und = np.sort(he, axis=1)
    _, counts = np.unique(und, axis=0, return_counts=True)
    assert counts.max() <= 2, "an edge has more than two faces"
    # vertex → faces consistency
    for v in range(N):
        for f in mesh.vf[v]:
            assert v in faces[f], f"vf[{v}] lists face {f} which does not use it"
    assert sum(len(x) for x in mesh.vf[:N]) == 3 * M, "vertex → face lists incomplete"
    # edge map consistency
    total = 0
    for key, fl in mesh.edge_faces.items():
        total += len(fl)
        for f in fl:
            r = mesh.root[faces[f]]
            assert key[0] in r and key[1] in r, f"edge map: face {f} lacks edge {key}"
    assert total == 3 * M, "edge map does not list every face edge once"
    # areas (minimum-image edges on a periodic domain)
    p = unwrapped_face_corners(mesh.positions, faces, mesh.period)
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    made = mesh._cracked[:M]
    if made.any():
        small = area[made].min()
        assert small >= AREA_FLOOR * mesh.mean_input_area, \
            f"sliver: a cracked face has area {small:.3g} < {AREA_FLOOR} × mean input area"
    # parameterisation
    b = mesh.corner_bary
    lo = -BARY_TOL
    if mesh.period is not None:
        # faces crossing the cell's diagonal or border reach out of their parameter
        # triangle by less than two input edge lengths (sim.periodic)
        lo -= 2.0 * mesh.mean_edge_length * math.sqrt(2.0) / float(mesh.period.min())
    assert b.min() >= lo, f"barycentric coordinate {b.min():.3g} outside its face"
    assert np.abs(b.sum(axis=2) - 1.0).max() <= BARY_TOL, "barycentric coordinates do not sum to 1"
    if mesh.param_positions is not None:
        pf = mesh.param_faces[mesh.face_param]  # (M, 3) parameter vertices
        rec = np.einsum("mkj,mjd->mkd", b, mesh.param_positions[pf])
        err = np.abs(min_image(rec - p, mesh.period)).max()
        assert err <= POS_TOL * mesh.size, f"barycentric coordinates miss the position by {err:.3g}"
    assert np.all(np.isfinite(mesh.stress)), "non-finite stress"
    # cracks are free boundaries with matched sides
    for key, e in mesh.crack_index.items():
        fl = mesh.edge_faces.get(key, [])
        assert len(fl) == 2, f"crack edge {key} has {len(fl)} faces"
        sides = [tuple(sorted(int(z) for z in faces[f] if mesh.root[z] in key)) for f in fl]
        assert sides[0] != sides[1], f"crack edge {key} is not separated"
