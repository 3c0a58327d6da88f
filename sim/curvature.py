"""Principal curvatures of a triangle mesh by the normal-cycle estimator.

Cohen-Steiner & Morvan, "Restricted Delaunay triangulations and normal cycle" (2003),
the operator cited as [4] by Iben & O'Brien 2009, §4.2.3.

Per vertex ``v`` (``A_v`` one third of the area of its one ring)::

    T_v = (1 / A_v) Σ_{edges e at v} ½ β(e) |e| ê êᵀ                 (3×3)

with ``β(e)`` the signed dihedral angle of the edge (positive where the surface is
convex with respect to its face normals, zero on boundary edges) and ``½|e|`` the length
of ``e`` inside v's barycentric cell.  For a smooth surface ``T ≈ k_min e_max e_maxᵀ +
k_max e_min e_minᵀ``: an edge bends the surface *across* itself, so the eigenvector of
the larger eigenvalue is the direction of **minimum** curvature and the principal
directions are swapped (rotated 90° in the tangent plane) when read off.

Per face, the tensors of the three corners are averaged and projected into the face's
frame, so every face gets curvatures and directions in its own plane.

The estimator works on the actual vertices of the faces it is given.  On a cracked
:class:`~sim.mesh.CrackMesh` the two sides of a crack use different vertices, so a crack
edge is a boundary edge and contributes nothing (fields are normally evaluated before
any crack exists, where this does not matter).
"""

from __future__ import annotations

import numpy as np

from .periodic import min_image, unwrapped_face_corners


def _edge_pairs(faces: np.ndarray, n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Half-edge pairs of interior edges: (K,) indices into the 3M half-edges, twice.

    Half-edge ``3f + k`` runs from ``faces[f, k]`` to ``faces[f, (k + 1) % 3]``.
    """
    a = faces.ravel()
    b = np.roll(faces, -1, axis=1).ravel()
    key = np.minimum(a, b) * n_vertices + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    same = ks[1:] == ks[:-1]
    if np.any(same[1:] & same[:-1]):
        raise ValueError("faces: expected an edge-manifold mesh (an edge has more than two "
                         "faces)")
    i = np.nonzero(same)[0]
    return order[i], order[i + 1]


def vertex_curvature_tensors(positions, faces, period=None) -> np.ndarray:
    """Normal-cycle curvature tensor ``T_v`` of every vertex (see module docstring).

    Parameters
    ----------
    positions : (N, 3) float — vertex positions.
    faces : (M, 3) int — consistently oriented triangles (counter-clockwise about the
        normal that counts as "outside").
    period : (Lx, Ly) or None — minimum-image edges on a periodic domain (:mod:`sim.periodic`).

    Returns
    -------
    (N, 3, 3) float64 — symmetric tensors, units 1/length; zero for vertices without
    faces.  Eigenvalues ≈ (k_max along the min-curvature direction, k_min along the
    max-curvature direction, ≈ 0 along the normal).
    """
    pos = np.asarray(positions, dtype=np.float64)
    fcs = np.asarray(faces, dtype=np.int64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"positions: expected shape (N, 3), got {pos.shape}")
    if fcs.ndim != 2 or fcs.shape[1] != 3:
        raise ValueError(f"faces: expected shape (M, 3), got {fcs.shape}")
    N = pos.shape[0]
    p = unwrapped_face_corners(pos, fcs, period)
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    dbl_area = np.linalg.norm(cross, axis=1)
    normal = cross / np.where(dbl_area > 0, dbl_area, 1.0)[:, None]

    h1, h2 = _edge_pairs(fcs, N)
    f1, f2 = h1 // 3, h2 // 3
    va = fcs.ravel()[h1]
    vb = np.roll(fcs, -1, axis=1).ravel()[h1]
    e = min_image(pos[vb] - pos[va], period)  # direction a→b as traversed by face f1
    length = np.linalg.norm(e, axis=1)
    ehat = e / np.where(length > 0, length, 1.0)[:, None]
    n1, n2 = normal[f1], normal[f2]
    # Signed dihedral angle: positive when f2 folds down behind f1 (convex).
    beta = np.arctan2(np.einsum("ij,ij->i", np.cross(n1, n2), ehat),
                      np.einsum("ij,ij->i", n1, n2))
    w = 0.5 * beta * length  # ½ β |e|: the part of e inside each end point's cell
    outer = (w[:, None, None] * ehat[:, :, None] * ehat[:, None, :]).reshape(-1, 9)

    T = np.zeros((N, 9))
    for c in range(9):
        T[:, c] = (np.bincount(va, outer[:, c], minlength=N)
                   + np.bincount(vb, outer[:, c], minlength=N))
    area_v = np.bincount(fcs.ravel(), np.repeat(dbl_area / 6.0, 3), minlength=N)
    T /= np.where(area_v > 0, area_v, 1.0)[:, None]
    return T.reshape(N, 3, 3)


def face_curvature_frames(positions, faces, frames, period=None
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Principal curvatures per face, with directions in each face's frame.

    Parameters
    ----------
    positions : (N, 3), faces : (M, 3) — as for :func:`vertex_curvature_tensors`.
    frames : (M, 3, 2) — orthonormal in-plane frame ``E`` of every face, right-handed
        with the face normal.

    Returns
    -------
    k1, k2 : (M,) signed principal curvatures (1/length), ``k1 ≥ k2``; positive where
        the surface is convex with respect to the face normal (a sphere with outward
        normals has ``k1 = k2 = 1/R``).
    u1, u2 : (M, 2) unit principal directions of k1 and k2 in each face's frame.
    """
    T = vertex_curvature_tensors(positions, faces, period)
    Tf = T[np.asarray(faces, dtype=np.int64)].mean(axis=1)  # (M, 3, 3)
    S = np.einsum("mki,mkl,mlj->mij", frames, Tf, frames)
    S = 0.5 * (S + np.swapaxes(S, 1, 2))
    lam, vec = np.linalg.eigh(S)  # ascending
    # The larger eigenvalue is k_max but its eigenvector is the min-curvature
    # direction (module docstring): the directions swap.
    return lam[:, 1], lam[:, 0], vec[:, :, 0], vec[:, :, 1]


def face_curvature(mesh) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Principal curvatures and directions of every face of a :class:`~sim.mesh.CrackMesh`.

    Parameters
    ----------
    mesh : CrackMesh — its current positions, faces and frames (crack edges count as
        boundary edges, see the module docstring).

    Returns
    -------
    k1, k2 : (M,) float64 — signed principal curvatures, ``k1 ≥ k2`` (1/length; both
        ``+1/R`` on a sphere of radius R with outward normals).
    d1, d2 : (M, 3) float64 — unit world principal directions of k1 and k2, in each
        face's plane and orthogonal to each other.
    """
    E = mesh.frames
    k1, k2, u1, u2 = face_curvature_frames(mesh.positions, mesh.faces, E, mesh.period)
    return k1, k2, np.einsum("mij,mj->mi", E, u1), np.einsum("mij,mj->mi", E, u2)
