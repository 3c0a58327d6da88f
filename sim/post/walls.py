"""Crack side walls: fill the widened gaps with walls down to the original crack line.

Iben & O'Brien 2009, §5: "To fill the gaps, we build rectangles connecting the displaced
crack node positions to the original positions, offset inward perpendicular to the
surface by a user specified amount.  This creates nice side-walls for the cracks"
(Figs. 11 and 12).

For every crack edge and each of its two sides, one quad (two triangles) joins the side's
displaced rim segment to the *bottom* segment: the original crack edge moved inward
(against the outward, area-weighted vertex normal) by the depth.  There is one bottom
vertex per crack root vertex, shared by the walls of both sides and of every crack edge
meeting there, so the walls of one crack form a V-shaped groove closed at the bottom;
the rim vertices are copies of the widened side vertices, so surface + walls are
watertight along the rims once those copies are welded (``Walls.source_vertex`` names
the surface vertex of each).  Walls are oriented consistently with the surface: each
wall face traverses its rim edge opposite to the surface face on that edge, so with the
surface's outward normals the wall normals point out of the material into the gap.

Only the open ends of a crack (where it meets a mesh boundary) stay open.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mesh import SimResult
from .gaps import crack_openings, require_positions, require_result, vertex_normals


@dataclass(frozen=True)
class Walls:
    """Side-wall mesh of the cracks.

    Attributes
    ----------
    positions : (K, 3) float64 — wall vertices: first the rim vertices (one per crack-side
        vertex of the surface, at its widened position), then the bottom vertices (one
        per crack root vertex).
    faces : (L, 3) int64 — wall triangles, two per crack edge and side, oriented so their
        normals point out of the material into the gap.
    depth : (K,) float64 — depth of each vertex below the rim: 0 at rims, the bottom
        offset at bottoms (mesh units).
    source_vertex : (K,) int64 — surface vertex each rim vertex copies (weld target), −1
        for bottom vertices.
    vertex_root : (K,) int64 — root vertex (in the result) of every wall vertex.
    face_edge : (L,) int64 — crack edge (row of ``SimResult.crack_roots``) of each face.
    face_side : (L,) int64 — 0 for side a (``crack_side_a``), 1 for side b.
    """

    positions: np.ndarray
    faces: np.ndarray
    depth: np.ndarray
    source_vertex: np.ndarray
    vertex_root: np.ndarray
    face_edge: np.ndarray
    face_side: np.ndarray


def side_walls(result: SimResult, widened, depth: float, proportional: bool = False) -> Walls:
    """Build crack side walls (§5, Figs. 11–12).

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult` — the crack record and original positions.
    widened : :class:`~sim.post.gaps.Widened` (or any object whose ``positions`` is an
        (N, 3) array of the result's vertices, e.g. a :class:`~sim.post.curl.Curl`) — the
        rim positions.
    depth : float > 0 — inward offset of the bottom below the original crack line: mesh
        units, or a multiple of the local opening when ``proportional``.
    proportional : bool — offset each bottom vertex by ``depth`` × the local opening, the
        mean :func:`~sim.post.gaps.crack_openings` of the crack edges at its root
        (measured on ``widened.positions``), so narrow cracks are shallow.

    Returns
    -------
    :class:`Walls`.

    Notes
    -----
    The inward direction at a crack root is minus the area-weighted normal of all faces
    around it on both sides (original positions), so both sides' walls share the bottom.
    """
    require_result(result)
    N = result.positions.shape[0]
    rim_pos = require_positions(getattr(widened, "positions", None), N, "widened.positions")
    d = float(depth)
    if not (math.isfinite(d) and d > 0):
        unit = "× local opening" if proportional else "mesh units"
        raise ValueError(f"depth: expected a finite depth > 0 ({unit}), got {depth!r}")
    roots = result.crack_roots
    E = roots.shape[0]
    sides = np.concatenate([result.crack_side_a, result.crack_side_b])  # (2E, 2)
    side_of = np.repeat(np.array([0, 1], np.int64), E)
    edge_of = np.tile(np.arange(E, dtype=np.int64), 2)
    keep = (sides >= 0).all(axis=1)
    sides, side_of, edge_of = sides[keep], side_of[keep], edge_of[keep]
    if sides.shape[0] == 0:
        z = np.zeros(0, np.int64)
        return Walls(np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0), z, z, z, z)

    rim_ids, rim_local = np.unique(sides, return_inverse=True)
    rim_local = rim_local.reshape(-1, 2)
    bot_ids, bot_local = np.unique(roots, return_inverse=True)
    bot_local = bot_local.reshape(-1, 2)[edge_of] + rim_ids.size

    # bottom: original crack line moved inward along the root normal
    n_root = vertex_normals(result.positions, result.faces, result.vertex_root,
                            result.period)[bot_ids]
    if proportional:
        open_e = crack_openings(result, rim_pos)
        s = np.zeros(N)
        c = np.zeros(N)
        np.add.at(s, roots.ravel(), np.repeat(open_e, 2))
        np.add.at(c, roots.ravel(), 1.0)
        bot_depth = d * s[bot_ids] / c[bot_ids]
    else:
        bot_depth = np.full(bot_ids.size, d)
    bottom = result.positions[bot_ids] - bot_depth[:, None] * n_root

    # orientation: traverse the rim edge opposite to the surface face on it
    F = result.faces
    he = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
    he = np.sort(he[:, 0] * N + he[:, 1])  # directed half-edge keys
    fwd_key = sides[:, 0] * N + sides[:, 1]
    rev_key = sides[:, 1] * N + sides[:, 0]
    fwd = _contains(he, fwd_key)
    missing = ~fwd & ~_contains(he, rev_key)
    if np.any(missing):
        i = int(np.nonzero(missing)[0][0])
        raise ValueError(f"result: crack side {sides[i].tolist()} of crack edge {edge_of[i]} "
                         f"is not an edge of any face")
    r0, r1 = rim_local[:, 0], rim_local[:, 1]
    b0, b1 = bot_local[:, 0], bot_local[:, 1]
    # surface traverses r0→r1: wall loop r1→r0→b0→b1; otherwise r0→r1→b1→b0
    t1 = np.where(fwd[:, None], np.column_stack([r1, r0, b0]), np.column_stack([r0, r1, b1]))
    t2 = np.where(fwd[:, None], np.column_stack([r1, b0, b1]), np.column_stack([r0, b1, b0]))
    faces = np.empty((2 * sides.shape[0], 3), np.int64)
    faces[0::2] = t1
    faces[1::2] = t2
    return Walls(
        positions=np.concatenate([rim_pos[rim_ids], bottom]),
        faces=faces,
        depth=np.concatenate([np.zeros(rim_ids.size), bot_depth]),
        source_vertex=np.concatenate([rim_ids, -np.ones(bot_ids.size, np.int64)]),
        vertex_root=np.concatenate([result.vertex_root[rim_ids], bot_ids]),
        face_edge=np.repeat(edge_of, 2),
        face_side=np.repeat(side_of, 2),
    )


def _contains(sorted_keys: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Membership of ``keys`` in the sorted array ``sorted_keys``."""
    i = np.searchsorted(sorted_keys, keys)
    i = np.minimum(i, sorted_keys.size - 1)
    return sorted_keys[i] == keys
