"""Per-vertex normals and tangent frames of the output mesh L (what the normal map is
baked against and what the exporters write as ``TANGENT``).

The frame follows MikkTSpace's construction: per face, the tangent and bitangent are the
directions of increasing u and of increasing v on the surface (from the UV derivatives);
per vertex they are accumulated with corner-angle weights, Gram–Schmidt-orthogonalised
against the vertex normal, and the handedness ``w = sign((N × T) · B)`` records mirrored
UVs (bitangent = (N × T)·w; docs/conventions.md, "tangent basis").  It is not
bit-identical to the reference MikkTSpace library (which also merges identical tangent
spaces across a vertex's faces and handles degenerate UVs in its own way; no maintained
Python binding of it installs here), so the exporters write these tangents explicitly
and engines use them instead of recomputing: baker and renderer then agree by
construction.

UV convention: glTF's, (0, 0) at the top-left of the image, v growing downward.  The
tangent points toward +u (image right) and the bitangent toward −v (image up), so that a
tangent-space normal with +Y green ("OpenGL") points toward the top of the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.post import vertex_normals  # area-weighted; group= shares normals across seams


@dataclass(frozen=True)
class TangentFrames:
    """normals (K, 3), tangents (K, 4) with w = ±1 handedness, bitangents (K, 3)."""

    normals: np.ndarray
    tangents: np.ndarray
    bitangents: np.ndarray


def corner_angles(positions: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M, 3) interior angle at each corner (radians)."""
    p = positions[faces]
    out = np.empty(faces.shape)
    for k in range(3):
        a = p[:, (k + 1) % 3] - p[:, k]
        b = p[:, (k + 2) % 3] - p[:, k]
        c = np.einsum("ij,ij->i", a, b) / np.maximum(
            np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        out[:, k] = np.arccos(np.clip(c, -1.0, 1.0))
    return out


def tangent_frames(positions: np.ndarray, faces: np.ndarray, uv: np.ndarray,
                   group: np.ndarray | None = None,
                   normals: np.ndarray | None = None) -> TangentFrames:
    """Tangent frames per vertex of a UV-mapped mesh (see module notes).

    Parameters
    ----------
    positions : (K, 3) float64 — vertices (seam vertices split, one UV each).
    faces : (M, 3) int64; uv : (K, 2) float64 (glTF convention).
    group : (K,) int64, optional — shared id of split vertices (e.g. the welded vertex of
        each atlas vertex), so normals are smooth across UV seams.
    normals : (K, 3) unit vertex normals to use, optional (default: area-weighted, by
        ``group``); e.g. a simplified mesh's normals taken from the dense input's.
    """
    p = positions[faces]
    t = uv[faces]
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    du1, du2 = t[:, 1, 0] - t[:, 0, 0], t[:, 2, 0] - t[:, 0, 0]
    # bitangent direction: increasing "up" = −v in the glTF image convention
    dv1, dv2 = -(t[:, 1, 1] - t[:, 0, 1]), -(t[:, 2, 1] - t[:, 0, 1])
    det = du1 * dv2 - du2 * dv1
    ok = np.abs(det) > 1e-20
    r = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
    T = (e1 * dv2[:, None] - e2 * dv1[:, None]) * r
    B = (e2 * du1[:, None] - e1 * du2[:, None]) * r
    w = corner_angles(positions, faces)
    K = len(positions)
    tacc = np.zeros((K, 3))
    bacc = np.zeros((K, 3))
    for k in range(3):
        np.add.at(tacc, faces[:, k], T * w[:, k : k + 1])
        np.add.at(bacc, faces[:, k], B * w[:, k : k + 1])
    N = vertex_normals(positions, faces, group) if normals is None else \
        np.asarray(normals, np.float64)
    if group is not None:
        tacc, bacc = _share_across_seams(tacc, bacc, N, np.asarray(group, np.int64))
    tan = tacc - N * np.einsum("ij,ij->i", tacc, N)[:, None]
    ln = np.linalg.norm(tan, axis=1)
    # vertices whose faces have degenerate UVs: any tangent orthogonal to N
    bad = ln < 1e-12
    if bad.any():
        alt = np.where(np.abs(N[bad, 0:1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
        alt = alt - N[bad] * np.einsum("ij,ij->i", alt, N[bad])[:, None]
        tan[bad] = alt
        ln[bad] = np.linalg.norm(alt, axis=1)
    tan /= ln[:, None]
    hand = np.where(np.einsum("ij,ij->i", np.cross(N, tan), bacc) < 0.0, -1.0, 1.0)
    bit = np.cross(N, tan) * hand[:, None]
    return TangentFrames(N, np.column_stack([tan, hand]), bit)


#: Split vertices (a UV seam) share one tangent when their own tangents lie within this
#: angle of the tangent of all their faces together, with the same handedness.
SEAM_SHARE_DEG = 30.0


def _share_across_seams(tacc, bacc, N, group):
    """Tangent sums shared by the split copies of a vertex whose UV frames agree.

    A UV seam splits a vertex; each copy accumulates only its own side's faces, so the
    two tangents differ even where the parameterisation continues across the seam (a
    chart cut and moved, a cylinder's wrap).  A renderer that interpolates them then
    sees a kink along the seam.  Copies whose own tangent is within
    :data:`SEAM_SHARE_DEG` of the whole fan's (and of the same handedness) take the
    fan's sums, so their frames are identical; copies across a rotated or mirrored seam
    keep their own."""
    K = tacc.shape[0]
    gt = np.zeros((int(group.max()) + 1, 3))
    gb = np.zeros_like(gt)
    np.add.at(gt, group, tacc)
    np.add.at(gb, group, bacc)
    gt, gb = gt[group], gb[group]

    def perp(v):
        v = v - N * np.einsum("ij,ij->i", v, N)[:, None]
        return v / np.maximum(np.linalg.norm(v, axis=1, keepdims=True), 1e-300)

    own, fan = perp(tacc), perp(gt)
    hand_own = np.einsum("ij,ij->i", np.cross(N, own), bacc) < 0
    hand_fan = np.einsum("ij,ij->i", np.cross(N, fan), gb) < 0
    share = (np.einsum("ij,ij->i", own, fan) > np.cos(np.radians(SEAM_SHARE_DEG))) & (
        hand_own == hand_fan) & (np.linalg.norm(gt, axis=1) > 0)
    # only where the vertex is really split (a copy with a different UV exists)
    copies = np.bincount(group, minlength=int(group.max()) + 1)[group] > 1
    share &= copies
    if not share.any():
        return tacc, bacc
    tacc, bacc = tacc.copy(), bacc.copy()
    tacc[share], bacc[share] = gt[share], gb[share]
    return tacc, bacc
