"""Per-corner crack distances for rendering thin cracks (Iben & O'Brien 2009, §5).

For glaze (Figs. 5–6) the paper renders cracks as dark lines with a shader instead of
opening gaps: "we treat each triangle separately and annotate its vertices with the
distance to a crack edge in the triangle, if present.  We split triangles with multiple
crack edges into triangles with only one crack edge to ensure that this distance metric
remains unique.  Otherwise, the entire element would be treated as a crack".

Each output face carries three corner distances (unshared between faces, so they can be
interpolated per triangle): for a face with one crack edge, the distance of each corner
to that edge (0 at its two end points, the point-segment distance at the third corner);
for a face without one, ``no_crack_distance`` everywhere.  A face with two or three crack
edges is split at its centroid into three triangles, each holding one of its edges (the
split inherits the face's orientation), so every output face has at most one crack edge.
Lines therefore end at vertices where a fan has faces without a crack edge; that is the
paper's scheme.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mesh import SimResult
from ..periodic import face_centroids, unwrapped_face_corners
from .gaps import require_result


@dataclass(frozen=True)
class ThinCracks:
    """Triangles annotated with their distance to the crack edge they hold.

    Attributes
    ----------
    positions : (N + S, 3) float64 — the result's vertices, then the S centroids of split
        faces.
    faces : (M', 3) int64 — triangles, in input-face order (a split face's three children
        consecutively, children ``k`` holding the parent's edge ``k`` = corners k, k+1).
    corner_distance : (M', 3) float64 — distance of each corner to the face's crack edge
        (mesh units), or ``no_crack_distance`` on faces without one.
    face_source : (M',) int64 — input face of each output face.
    crack_edge : (M',) int64 — crack edge (row of ``SimResult.crack_roots``) on the face, −1
        if none.
    """

    positions: np.ndarray
    faces: np.ndarray
    corner_distance: np.ndarray
    face_source: np.ndarray
    crack_edge: np.ndarray


def point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Euclidean distance from points ``p`` to segments ``[a, b]``, all (..., 3) → (...)."""
    ab = b - a
    ll = np.einsum("...i,...i->...", ab, ab)
    t = np.einsum("...i,...i->...", p - a, ab) / np.where(ll > 0, ll, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def face_crack_edges(result: SimResult) -> np.ndarray:
    """(M, 3) crack edge id on each face's edge ``k`` (corners k, k+1), −1 where none.

    An edge is a crack edge when the roots of its end points are those of a crack edge.
    """
    N = result.positions.shape[0]
    cr = np.sort(result.crack_roots, axis=1)
    ckey = cr[:, 0] * N + cr[:, 1]
    order = np.argsort(ckey)
    skey = ckey[order]
    r = result.vertex_root[result.faces]
    u, w = r, np.roll(r, -1, axis=1)
    key = np.minimum(u, w) * N + np.maximum(u, w)
    if skey.size == 0:
        return -np.ones(key.shape, np.int64)
    i = np.minimum(np.searchsorted(skey, key), skey.size - 1)
    return np.where(skey[i] == key, order[i], -1).astype(np.int64)


def thin_crack_data(result: SimResult, no_crack_distance: float = math.inf) -> ThinCracks:
    """Split multi-crack triangles and annotate corners with crack distances (§5, glaze).

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult` — original (unwidened) positions are used.
    no_crack_distance : float > 0 — corner distance on faces without a crack edge; the
        default ``inf`` means "no crack"; pass a finite large value (e.g. the mesh size)
        for formats that cannot store infinities.

    Returns
    -------
    :class:`ThinCracks` — the total area equals the input's (centroid splits).
    """
    require_result(result)
    ncd = float(no_crack_distance)
    if not ncd > 0:  # also rejects NaN
        raise ValueError(f"no_crack_distance: expected > 0 (inf allowed), got "
                         f"{no_crack_distance!r}")
    P, F = result.positions, result.faces
    N, M = P.shape[0], F.shape[0]
    ce = face_crack_edges(result)
    split = (ce >= 0).sum(axis=1) >= 2
    S = int(split.sum())
    counts = np.where(split, 3, 1)
    face_source = np.repeat(np.arange(M, dtype=np.int64), counts)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    Mo = int(counts.sum())
    out_f = np.empty((Mo, 3), np.int64)
    out_e = -np.ones(Mo, np.int64)
    # local edge (corners k, k+1) that holds the crack: 0 for no crack
    kloc = np.zeros(Mo, np.int64)

    keep = ~split
    ik = start[keep]
    out_f[ik] = F[keep]
    has = ce[keep] >= 0
    kloc[ik] = np.argmax(has, axis=1)
    out_e[ik] = np.where(has.any(axis=1), ce[keep][np.arange(has.shape[0]), kloc[ik]], -1)

    sf = np.nonzero(split)[0]
    cent_id = N + np.arange(S, dtype=np.int64)
    for k in range(3):
        ix = start[split] + k
        out_f[ix] = np.column_stack([F[sf, k], F[sf, (k + 1) % 3], cent_id])
        out_e[ix] = ce[sf, k]
        kloc[ix] = 0  # the child's edge 0 is the parent's edge k
    positions = np.concatenate([P, face_centroids(P, F[sf], result.period)])

    rows = np.arange(Mo)
    corners = unwrapped_face_corners(positions, out_f, result.period)  # min image
    a = corners[rows, kloc]
    b = corners[rows, (kloc + 1) % 3]
    dist = point_segment_distance(corners, a[:, None], b[:, None])
    dist[rows, kloc] = 0.0
    dist[rows, (kloc + 1) % 3] = 0.0
    dist[out_e < 0] = ncd
    return ThinCracks(positions=positions, faces=out_f, corner_distance=dist,
                      face_source=face_source, crack_edge=out_e)
