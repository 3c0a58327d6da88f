"""Curling of crack edges (Iben & O'Brien 2009, §5, Fig. 13).

"We use the magnitude of the result from Eq. (15), giving the distance the node moved
on the surface.  We then move the crack nodes in the normal direction by a user-defined
portion of this displacement.  By iteratively propagating this change to the surrounding
nodes, we produce a lifting effect."

Ring 0 is every crack-side vertex (both sides of every crack edge, tips included); it is
lifted by ``lift × |on-surface displacement|``.  Ring ``k`` (``k = 1 … rings``) is every
vertex not in an earlier ring with a neighbour in ring ``k − 1``; it is lifted by
``falloff ×`` the largest height among those neighbours.  Vertices farther away stay put.
The neighbourhood is the edge graph of the cracked mesh, in which the two sides of a crack
are different vertices, so a lift never crosses a crack.  The paper does not give the
propagation rule; this geometric decay per ring is our choice.

The ring rule is blocky on an irregular mesh: the rim heights follow each vertex's own
displacement and the ring of a vertex its hop count, so the lifted field is speckled
along the rims (a baked curl or height map shows it).  ``smooth`` > 0 then averages the
heights with their neighbours on the same graph (``smooth`` Jacobi steps
h ← ½ h + ½ mean of the neighbours), which keeps them in [0, max], never crosses a
crack, and spreads the lift by at most ``smooth`` more rings; our choice too, for
smooth rims (the baker uses it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mesh import SimResult
from .gaps import Widened, require_positions, require_result, vertex_normals


@dataclass(frozen=True)
class Curl:
    """Surface after curling.

    Attributes
    ----------
    positions : (N, 3) float64 — widened positions lifted along the vertex normal.
    height : (N,) float64 — lift of each vertex along its normal (mesh units, ≥ 0).
    ring : (N,) int64 — ring index (0 on crack rims, up to ``rings``), −1 beyond.
    """

    positions: np.ndarray
    height: np.ndarray
    ring: np.ndarray


def vertex_edges(faces: np.ndarray) -> np.ndarray:
    """(U, 2) int64 unique undirected edges (actual vertex pairs, smaller id first)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def curl(result: SimResult, widened: Widened, lift: float = 0.5, falloff: float = 0.5,
         rings: int = 3, smooth: int = 0) -> Curl:
    """Lift crack rims and their neighbourhood along the normal (§5, Fig. 13).

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult` — mesh topology and crack sides.
    widened : :class:`~sim.post.gaps.Widened` — positions to lift and the on-surface
        displacement whose magnitude sets the rim lift.
    lift : float ≥ 0 — rim height as a fraction of ``|widened.displacement|``.
    falloff : float in [0, 1] — height ratio from one ring to the next.
    rings : int ≥ 0 — number of rings beyond the rim that are lifted.
    smooth : int ≥ 0 — Jacobi smoothing steps of the heights over the cracked mesh's
        edges (module notes; 0: the ring rule as it is).

    Returns
    -------
    :class:`Curl` — ``positions = widened.positions + height · n`` with ``n`` the
    area-weighted vertex normal of the widened surface.
    """
    require_result(result)
    N = result.positions.shape[0]
    if not isinstance(widened, Widened):
        raise ValueError(f"widened: expected a sim.post.Widened, got {type(widened).__name__}")
    pos = require_positions(widened.positions, N, "widened.positions")
    disp = require_positions(widened.displacement, N, "widened.displacement")
    lift = float(lift)
    falloff = float(falloff)
    if not (math.isfinite(lift) and lift >= 0):
        raise ValueError(f"lift: expected a finite fraction ≥ 0 of the displacement, "
                         f"got {lift!r}")
    if not 0.0 <= falloff <= 1.0:
        raise ValueError(f"falloff: expected a ratio in [0, 1], got {falloff!r}")
    if int(rings) != rings or rings < 0:
        raise ValueError(f"rings: expected an integer ≥ 0, got {rings!r}")
    rings = int(rings)
    if int(smooth) != smooth or smooth < 0:
        raise ValueError(f"smooth: expected an integer ≥ 0, got {smooth!r}")

    ring = -np.ones(N, np.int64)
    height = np.zeros(N)
    rim = np.unique(np.concatenate([result.crack_side_a, result.crack_side_b]).ravel())
    rim = rim[rim >= 0]
    ring[rim] = 0
    height[rim] = lift * np.linalg.norm(disp[rim], axis=1)
    if rings > 0 and rim.size:
        ed = vertex_edges(result.faces)
        src = np.concatenate([ed[:, 0], ed[:, 1]])  # both directions
        dst = np.concatenate([ed[:, 1], ed[:, 0]])
        for k in range(1, rings + 1):
            sel = (ring[src] == k - 1) & (ring[dst] < 0)
            if not np.any(sel):
                break
            new = np.unique(dst[sel])
            np.maximum.at(height, dst[sel], falloff * height[src[sel]])
            ring[new] = k
    if smooth and rim.size:
        height = smooth_on_edges(height, vertex_edges(result.faces), int(smooth))
    n = vertex_normals(pos, result.faces, period=result.period)
    return Curl(positions=pos + height[:, None] * n, height=height, ring=ring)


def smooth_on_edges(values: np.ndarray, edges: np.ndarray, steps: int) -> np.ndarray:
    """``steps`` Jacobi steps v ← ½ v + ½ (mean of the edge neighbours) of a per-vertex
    field (N,) over undirected ``edges`` (U, 2); isolated vertices keep their value."""
    v = np.asarray(values, np.float64).copy()
    src = np.concatenate([edges[:, 0], edges[:, 1]])
    dst = np.concatenate([edges[:, 1], edges[:, 0]])
    deg = np.bincount(dst, minlength=v.size).astype(np.float64)
    has = deg > 0
    for _ in range(steps):
        acc = np.bincount(dst, weights=v[src], minlength=v.size)
        v = np.where(has, 0.5 * v + 0.5 * acc / np.maximum(deg, 1.0), v)
    return v
