"""Gap widening: move the nodes by their accumulated virtual displacement (Eq. 15).

Iben & O'Brien 2009, §5: during relaxation every node's displacement ``γ g`` of Eq. 4 is
summed, ``Δ_T p[n] = Σ_{i=1}^{R} γ g[n]`` (Eq. 15), and after the simulation the nodes
are displaced by it, which opens gaps where the cracks are.  The simulation records
``SimResult.displacement = Σ Δt·g`` (γ = 1 per unit simulated time); here ``gamma``
scales it into mesh units.

The paper describes the displacement as "the distance the node moved on the surface",
so the nodes are moved *on the surface*: each node's displacement is projected onto its
tangent plane (normal = area-weighted mean of its incident faces' normals) before it is
applied.  On a flat mesh this changes nothing; on a curved one it keeps the gap opening
in the surface instead of lifting nodes off it.

Crack sides are distinct vertices (:class:`sim.mesh.SimResult`), each with its own
displacement, so the two sides of a crack move apart while uncracked regions move as a
continuous field.  Inverted or poor triangles that a large γ may produce are tolerated,
as in the paper ("Poorly shaped or inverted triangles that may result do not create
difficulties at this stage"); :func:`widen_to` picks γ from a target crack width.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mesh import SimResult


@dataclass(frozen=True)
class Widened:
    """Surface after gap widening.

    Attributes
    ----------
    positions : (N, 3) float64 — displaced vertex positions (mesh units), same vertex
        order and faces as the :class:`~sim.mesh.SimResult`.
    displacement : (N, 3) float64 — the displacement applied to each vertex
        (``gamma`` × the tangent part of ``SimResult.displacement``), mesh units.
    gamma : float — the scale used (mesh units per unit of accumulated displacement).
    """

    positions: np.ndarray
    displacement: np.ndarray
    gamma: float


def require_result(result) -> SimResult:
    """Check that ``result`` is a :class:`~sim.mesh.SimResult` (shared by ``sim.post``)."""
    if not isinstance(result, SimResult):
        raise ValueError(f"result: expected a sim.SimResult, got {type(result).__name__}")
    return result


def require_positions(positions, n: int, name: str) -> np.ndarray:
    """``positions`` as a finite (n, 3) float64 array, or ValueError naming ``name``."""
    p = np.asarray(positions, dtype=np.float64)
    if p.shape != (n, 3):
        raise ValueError(f"{name}: expected positions of shape ({n}, 3) (one row per vertex "
                         f"of the result), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name}: expected finite positions, found NaN or inf")
    return p


def vertex_normals(positions: np.ndarray, faces: np.ndarray,
                   group: np.ndarray | None = None) -> np.ndarray:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    positions : (N, 3) float64 — vertex positions.
    faces : (M, 3) int64 — counter-clockwise triangles (normal = right-hand rule).
    group : (N,) int64, optional — accumulate over vertices with the same group id (e.g.
        ``SimResult.vertex_root``, so both sides of a crack share one normal); the normal
        of vertex ``v`` is then that of ``group[v]``'s group.

    Returns
    -------
    (N, 3) float64 — Σ over incident faces of (p1 − p0) × (p2 − p0) (twice the area times
    the unit normal), normalised; rows of vertices without faces are zero.
    """
    p = positions[faces]
    fn = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    ids = faces if group is None else group[faces]
    acc = np.zeros((positions.shape[0], 3))
    for k in range(3):
        np.add.at(acc, ids[:, k], fn)
    if group is not None:
        acc = acc[group]
    ln = np.linalg.norm(acc, axis=1, keepdims=True)
    return np.divide(acc, ln, out=np.zeros_like(acc), where=ln > 0)


def surface_displacement(result: SimResult) -> np.ndarray:
    """(N, 3) tangent part of ``result.displacement`` (Eq. 15 with γ = 1).

    ``d − (d·n) n`` with ``n`` the area-weighted vertex normal of the cracked mesh at the
    original positions (each crack side from its own faces).
    """
    require_result(result)
    n = vertex_normals(result.positions, result.faces)
    d = result.displacement
    return d - np.einsum("ij,ij->i", d, n)[:, None] * n


def crack_openings(result: SimResult, positions) -> np.ndarray:
    """(E,) width of every crack edge: distance between the midpoints of its two sides.

    Parameters
    ----------
    result : the simulation result (gives ``crack_side_a``, ``crack_side_b``).
    positions : (N, 3) — vertex positions to measure on (e.g. ``Widened.positions``).

    Returns
    -------
    (E,) float64, mesh units; 0 for the unwidened result (both sides coincide).
    """
    require_result(result)
    p = require_positions(positions, result.positions.shape[0], "positions")
    ma = p[result.crack_side_a].mean(axis=1)
    mb = p[result.crack_side_b].mean(axis=1)
    return np.linalg.norm(ma - mb, axis=1)


def widen(result: SimResult, gamma: float) -> Widened:
    """Displace every node by ``gamma`` × its on-surface accumulated displacement (Eq. 15).

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult` — its ``displacement`` is Σ Δt·g (Eq. 15, γ = 1).
    gamma : float ≥ 0 — γ of Eq. 15: mesh units per unit of accumulated displacement.

    Returns
    -------
    :class:`Widened` — ``positions = result.positions + gamma · t`` where ``t`` is the
    tangent part of the displacement (:func:`surface_displacement`).  Departs from the
    paper's literal ``p + Δ_T p`` only by the projection onto the surface, which the
    paper's wording ("the distance the node moved on the surface") implies.
    """
    require_result(result)
    g = float(gamma)
    if not (math.isfinite(g) and g >= 0):
        raise ValueError(f"gamma: expected a finite scale ≥ 0 (mesh units per unit of "
                         f"accumulated displacement), got {gamma!r}")
    disp = g * surface_displacement(result)
    return Widened(positions=result.positions + disp, displacement=disp, gamma=g)


def widen_to(result: SimResult, max_gap: float) -> Widened:
    """:func:`widen` with γ chosen so that the widest crack opening equals ``max_gap``.

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult` with at least one crack edge whose sides move
        apart.
    max_gap : float > 0 — the largest opening (:func:`crack_openings`) wanted, mesh units.

    Returns
    -------
    :class:`Widened`.

    Notes
    -----
    The opening of edge ``e`` is ``|d0_e + γ d1_e|`` (``d0`` the midpoint difference at the
    original positions, 0 in a simulation result; ``d1`` that of the displacements).  Each
    is convex in γ, so the largest one first reaches ``max_gap`` at ``γ* = min_e γ_e``,
    where ``γ_e`` is the positive root of ``|d0_e + γ d1_e|² = max_gap²``: solved in closed
    form, exact to rounding.
    """
    require_result(result)
    gap = float(max_gap)
    if not (math.isfinite(gap) and gap > 0):
        raise ValueError(f"max_gap: expected a finite width > 0 (mesh units), got {max_gap!r}")
    if result.crack_roots.shape[0] == 0:
        raise ValueError("result: expected at least one crack edge to widen, got none")
    t = surface_displacement(result)
    sa, sb = result.crack_side_a, result.crack_side_b
    d0 = result.positions[sa].mean(axis=1) - result.positions[sb].mean(axis=1)
    d1 = t[sa].mean(axis=1) - t[sb].mean(axis=1)
    a = np.einsum("ij,ij->i", d1, d1)
    b = 2.0 * np.einsum("ij,ij->i", d0, d1)
    c = np.einsum("ij,ij->i", d0, d0) - gap * gap
    if np.any(c >= 0):
        raise ValueError(f"max_gap: expected more than the widest opening before widening "
                         f"({math.sqrt(float(c.max()) + gap * gap)!r}), got {gap!r}")
    ok = a > 0
    if not np.any(ok):
        raise ValueError("result: no crack edge opens under its displacement (all crack "
                         "sides move together), so no gamma reaches max_gap")
    a, b, c = a[ok], b[ok], c[ok]
    root = np.sqrt(b * b - 4.0 * a * c)  # > |b| because c < 0
    # positive root of a γ² + b γ + c, in the cancellation-free form for each sign of b
    gam = np.where(b >= 0, -2.0 * c / (b + root), (root - b) / (2.0 * a))
    return widen(result, float(gam.min()))
