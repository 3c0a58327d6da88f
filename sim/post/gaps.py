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

On a periodic domain (``SimResult.period``, :mod:`sim.periodic`) every edge vector,
face normal and crack-side midpoint is taken at its minimum image; widened positions may
then leave the cell by the displacement (draw faces with ``unwrapped_face_corners``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..mesh import SimResult
from ..periodic import face_cross, midpoints, min_image, unwrapped_face_corners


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
                   group: np.ndarray | None = None, period=None) -> np.ndarray:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    positions : (N, 3) float64 — vertex positions.
    faces : (M, 3) int64 — counter-clockwise triangles (normal = right-hand rule).
    group : (N,) int64, optional — accumulate over vertices with the same group id (e.g.
        ``SimResult.vertex_root``, so both sides of a crack share one normal); the normal
        of vertex ``v`` is then that of ``group[v]``'s group.
    period : (Lx, Ly) or None — minimum-image edges on a periodic domain.

    Returns
    -------
    (N, 3) float64 — Σ over incident faces of (p1 − p0) × (p2 − p0) (twice the area times
    the unit normal), normalised; rows of vertices without faces are zero.
    """
    fn = face_cross(positions, faces, period)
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
    n = vertex_normals(result.positions, result.faces, period=result.period)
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
    if result.period is None:
        ma = p[result.crack_side_a].mean(axis=1)
        mb = p[result.crack_side_b].mean(axis=1)
        return np.linalg.norm(ma - mb, axis=1)
    ma = midpoints(p, result.crack_side_a, result.period)
    mb = midpoints(p, result.crack_side_b, result.period)
    return np.linalg.norm(min_image(ma - mb, result.period), axis=1)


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


def widen_to(result: SimResult, max_gap: float, shape: "GapShape | None" = None) -> Widened:
    """:func:`widen` with γ chosen so that the widest crack opening equals ``max_gap``.

    Parameters
    ----------
    result : :class:`~sim.mesh.SimResult` with at least one crack edge whose sides move
        apart.
    max_gap : float > 0 — the largest opening (:func:`crack_openings`) wanted, mesh units.
    shape : :class:`GapShape` or None — widen by :func:`shaped_displacement` (openings
        smooth along each crack, tapering to zero at its tips, open boundaries held)
        instead of the raw on-surface displacement of Eq. 15 (None, the paper).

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
    t = surface_displacement(result) if shape is None else shaped_displacement(result, shape)
    sa, sb = result.crack_side_a, result.crack_side_b
    if result.period is None:
        d0 = result.positions[sa].mean(axis=1) - result.positions[sb].mean(axis=1)
    else:
        d0 = min_image(midpoints(result.positions, sa, result.period)
                       - midpoints(result.positions, sb, result.period), result.period)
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
    gam = float(np.where(b >= 0, -2.0 * c / (b + root), (root - b) / (2.0 * a)).min())
    if shape is None:
        return widen(result, gam)
    return Widened(positions=result.positions + gam * t, displacement=gam * t, gamma=gam)


@dataclass(frozen=True)
class GapShape:
    """How :func:`shaped_displacement` shapes the gaps (lengths in crack edges).

    Attributes
    ----------
    smooth_edges : float ≥ 0 — the opening is smoothed along the crack graph over about
        this many edges (std of the smoothing kernel), so a crack keeps its width where a
        later, narrower part continues it (Eq. 15 sums the displacement over each part's
        own lifetime, so the parts would differ).
    taper_edges : float > 0 — from a tip the opening rises as √(s / ℓ) over ``ℓ`` = this
        many mean crack edges (the opening profile near a crack tip in linear elastic
        fracture), and is 0 at the tip.
    spread_rings : int ≥ 0 — the change at each crack side fades over this many rings of
        vertices on that side (linearly), so the faces beside a crack are not sheared.
    hold_boundary : bool — vertices on an open (non-crack) boundary do not move across
        it: the widened surface keeps the outline of the mesh, so it still covers its UV
        charts, and a crack that reaches the boundary opens along it.
    min_fraction : float in [0, 1) — every crack opens at least this fraction of the
        widest opening (before the taper at its tips): an artistic floor for cracks that
        formed late or in a lightly relaxed pass (Fig. 9's letters), 0 by default.
    outlier_factor : float > 0 or None — a crack vertex's displacement is limited to this
        many times the 90th percentile of the crack vertices' (None: no limit).  A few
        vertices that hang on one face (a spike cut out by crossing cracks) accumulate
        tens of times the typical displacement (Eq. 15 sums it over the whole run, and
        nothing holds such a corner); unlimited, they would set the widest opening, so
        every other gap would be scaled down to a hairline and they would open as stars.
    """

    smooth_edges: float = 4.0
    taper_edges: float = 4.0
    spread_rings: int = 3
    hold_boundary: bool = True
    min_fraction: float = 0.0
    outlier_factor: float | None = 1.5

    def __post_init__(self):
        if not (math.isfinite(self.smooth_edges) and self.smooth_edges >= 0):
            raise ValueError(f"GapShape.smooth_edges: expected ≥ 0 edges, got {self.smooth_edges!r}")
        if not (math.isfinite(self.taper_edges) and self.taper_edges > 0):
            raise ValueError(f"GapShape.taper_edges: expected > 0 edges, got {self.taper_edges!r}")
        if int(self.spread_rings) != self.spread_rings or self.spread_rings < 0:
            raise ValueError(f"GapShape.spread_rings: expected an integer ≥ 0, got "
                             f"{self.spread_rings!r}")
        if self.outlier_factor is not None and not (math.isfinite(self.outlier_factor)
                                                    and self.outlier_factor > 0):
            raise ValueError(f"GapShape.outlier_factor: expected None or > 0, got "
                             f"{self.outlier_factor!r}")
        if not 0.0 <= self.min_fraction < 1.0:
            raise ValueError(f"GapShape.min_fraction: expected a fraction in [0, 1), got "
                             f"{self.min_fraction!r}")


def open_boundary_hold(result: SimResult, vectors: np.ndarray) -> np.ndarray:
    """``vectors`` (N, 3) with the component across the mesh's open boundary removed.

    An open boundary edge is an edge of one face that is not a crack edge.  Each gives
    its two vertices its in-surface conormal ``(p_w − p_u) × n_f``; the directions where
    ``Σ c cᵀ`` exceeds ½ are removed (one on a straight boundary, both at a corner), as
    :mod:`sim.constraints` does during relaxation.
    """
    F = result.faces
    N = result.positions.shape[0]
    u, w = F.ravel(), np.roll(F, -1, axis=1).ravel()
    key = np.minimum(u, w) * N + np.maximum(u, w)
    uniq, counts = np.unique(key, return_counts=True)
    once = np.isin(key, uniq[counts == 1])
    roots = result.vertex_root
    rk = lambda a, b: np.minimum(a, b) * N + np.maximum(a, b)  # noqa: E731
    crack = np.isin(rk(roots[u], roots[w]), rk(result.crack_roots[:, 0], result.crack_roots[:, 1]))
    sel = np.nonzero(once & ~crack)[0]
    out = np.array(vectors, dtype=np.float64, copy=True)
    if sel.size == 0:
        return out
    P = result.positions
    fn = face_cross(P, F, result.period)
    c = np.cross(min_image(P[w[sel]] - P[u[sel]], result.period), fn[sel // 3])
    c /= np.maximum(np.linalg.norm(c, axis=1, keepdims=True), 1e-300)
    S = np.zeros((N, 3, 3))
    cc = np.einsum("ki,kj->kij", c, c)
    np.add.at(S, u[sel], cc)
    np.add.at(S, w[sel], cc)
    vs = np.unique(np.concatenate([u[sel], w[sel]]))
    lam, U = np.linalg.eigh(S[vs])
    for k in range(3):
        held = lam[:, k] > 0.5
        d = U[held, :, k]
        x = out[vs[held]]
        out[vs[held]] = x - np.einsum("ij,ij->i", x, d)[:, None] * d
    return out


def limit_outliers(result: SimResult, t: np.ndarray, factor: float) -> np.ndarray:
    """(N, 3) ``t`` with every crack vertex's vector shortened to at most ``factor`` × the
    90th percentile of the crack vertices' lengths (:class:`GapShape` ``outlier_factor``)."""
    sides = np.concatenate([result.crack_side_a.ravel(), result.crack_side_b.ravel()])
    cv = np.unique(sides[sides >= 0])
    if cv.size == 0:
        return t
    mag = np.linalg.norm(t[cv], axis=1)
    cap = factor * float(np.quantile(mag, 0.9))
    over = mag > cap
    if cap <= 0 or not np.any(over):
        return t
    out = t.copy()
    out[cv[over]] *= (cap / mag[over])[:, None]
    return out


def shaped_displacement(result: SimResult, shape: GapShape = GapShape()) -> np.ndarray:
    """(N, 3) on-surface displacement whose crack openings are smooth and tapered.

    The paper widens by the accumulated displacement itself (Eq. 15); its openings jump
    where a crack grew in stages and stay open up to the tip.  Here:

    1. the raw opening of each crack edge (:func:`crack_openings` of
       :func:`surface_displacement`) is averaged onto its root vertices and smoothed
       along the crack graph (``smooth_edges``);
    2. it is raised to ``min_fraction`` of the widest, then tapered to zero at crack tips (``taper_edges``, √ profile); crack ends on a
       mesh boundary are not tips;
    3. every side copy of a crack vertex moves by the mean displacement of its copies
       plus half the opening, into its own wedge of faces (the area-weighted direction
       from the vertex to its faces' centroids, in the tangent plane), so the two sides
       of a crack part by exactly the shaped opening;
    4. the change is spread onto the vertices beside the crack over ``spread_rings``
       rings (not across cracks), and open-boundary vertices are held across the
       boundary (``hold_boundary``, :func:`open_boundary_hold`).

    Units are those of ``result.displacement`` (Eq. 15 with γ = 1).
    """
    require_result(result)
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    t = surface_displacement(result)
    if shape.hold_boundary:
        t = open_boundary_hold(result, t)
    E = result.crack_roots.shape[0]
    if E == 0:
        return t
    if shape.outlier_factor is not None:
        t = limit_outliers(result, t, shape.outlier_factor)
    P = result.positions
    N = P.shape[0]
    roots = result.crack_roots
    sa, sb = result.crack_side_a, result.crack_side_b
    ok = (sa >= 0).all(axis=1) & (sb >= 0).all(axis=1)
    open_e = np.zeros(E)
    open_e[ok] = np.linalg.norm(t[sa[ok]].mean(axis=1) - t[sb[ok]].mean(axis=1), axis=1)
    # 1. per root vertex, smoothed along the crack graph
    R, inv = np.unique(roots, return_inverse=True)
    inv = inv.reshape(-1, 2)
    nR = R.size
    w = np.bincount(inv.ravel(), np.repeat(open_e, 2), nR) / np.bincount(inv.ravel(), None, nR)
    seg = np.linalg.norm(min_image(P[roots[:, 1]] - P[roots[:, 0]], result.period), axis=1)
    A = coo_matrix((np.concatenate([seg, seg]), (np.concatenate([inv[:, 0], inv[:, 1]]),
                                                  np.concatenate([inv[:, 1], inv[:, 0]]))),
                   shape=(nR, nR)).tocsr()
    adj = A.copy()
    adj.data[:] = 1.0
    deg = np.asarray(adj.sum(axis=1)).ravel()
    for _ in range(int(math.ceil(2.0 * shape.smooth_edges ** 2))):  # kernel std ≈ √(n/2)
        w = 0.5 * w + 0.5 * (adj @ w) / deg
    w = np.maximum(w, shape.min_fraction * w.max())
    # 2. taper to zero at tips: crack-graph degree 1, not on a mesh boundary
    from ..mesh import FIXED, FREE

    on_bnd = np.zeros(N, bool)
    on_bnd[result.vertex_root[(result.vertex_flags & (FREE | FIXED)) != 0]] = True
    tips = np.nonzero((deg == 1) & ~on_bnd[R])[0]
    if tips.size:
        s = dijkstra(A, directed=False, indices=tips, min_only=True)
        w = w * np.sqrt(np.minimum(1.0, s / (shape.taper_edges * seg.mean())))
    # 3. each side copy moves half the opening into its own wedge
    root_of = np.full(N, -1, np.int64)
    root_of[R] = np.arange(nR)
    idx = root_of[result.vertex_root]
    copies = np.nonzero(idx >= 0)[0]
    F = result.faces
    corners = unwrapped_face_corners(P, F, result.period)
    fn = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(fn, axis=1)
    cen = corners.mean(axis=1)
    into = np.zeros((N, 3))
    for k in range(3):
        np.add.at(into, F[:, k], area[:, None] * (cen - corners[:, k]))
    nrm = vertex_normals(P, F, result.vertex_root, result.period)
    # along a crack (root of crack degree 1 or 2) the sides part perpendicular to it;
    # at junctions each copy moves into its own wedge
    d = min_image(P[roots[:, 1]] - P[roots[:, 0]], result.period)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    T = np.zeros((nR, 3, 3))  # the crack line at a root: main axis of its edges' directions
    dd = np.einsum("ki,kj->kij", d, d)
    np.add.at(T, inv[:, 0], dd)
    np.add.at(T, inv[:, 1], dd)
    tan = np.linalg.eigh(T)[1][:, :, 2]
    across = np.cross(nrm[copies], tan[idx[copies]])
    side = np.sign(np.einsum("ij,ij->i", across, into[copies]))
    line = (deg[idx[copies]] <= 2) & (np.linalg.norm(across, axis=1) > 1e-12) & (side != 0)
    into[copies[line]] = side[line, None] * across[line]
    into -= np.einsum("ij,ij->i", into, nrm)[:, None] * nrm
    if shape.hold_boundary:
        into = open_boundary_hold(result, into)
    into /= np.maximum(np.linalg.norm(into, axis=1, keepdims=True), 1e-300)
    mean = np.zeros((nR, 3))
    np.add.at(mean, idx[copies], t[copies])
    mean /= np.bincount(idx[copies], None, nR)[:, None]
    target = mean[idx[copies]] + 0.5 * w[idx[copies], None] * into[copies]
    delta = np.zeros((N, 3))
    delta[copies] = target - t[copies]
    # 4. fade the change over the rings beside the crack (cracks separate the sides)
    if shape.spread_rings:
        e = np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])
        src, dst = np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])
        ring = np.full(N, -1, np.int64)
        ring[copies] = 0
        for k in range(1, shape.spread_rings + 1):
            sel = (ring[src] == k - 1) & (ring[dst] < 0)
            if not np.any(sel):
                break
            acc = np.zeros((N, 3))
            cnt = np.zeros(N)
            np.add.at(acc, dst[sel], delta[src[sel]])
            np.add.at(cnt, dst[sel], 1.0)
            new = np.nonzero(cnt > 0)[0]
            fade = 1.0 - k / (shape.spread_rings + 1.0)
            # ring k keeps the mean change of its ring k−1 neighbours, scaled so that
            # ring k has fade × the crack's change
            prev = 1.0 - (k - 1) / (shape.spread_rings + 1.0)
            delta[new] = acc[new] / cnt[new, None] * (fade / prev)
            ring[new] = k
    out = t + delta
    if shape.hold_boundary:
        out = open_boundary_hold(result, out)
    return out
