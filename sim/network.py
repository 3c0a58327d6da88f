"""Statistics of a crack network: the measures that turn the paper's qualitative claims
(Iben & O'Brien 2009, §4–§6, Figs. 3, 5, 7, 8, 11, 12) into numbers.

Every function works on a crack *graph*: ``points`` (P, d) float64 (d = 2 or 3, mesh
units) and ``edges`` (E, 2) int64 index pairs — the root vertices and crack edges of a
:class:`sim.SimResult` (:func:`crack_graph`) or the ``vertices``/``edges`` of a
``cracks.json``.  No I/O, no plotting.

Measures
--------
* :func:`orientation_moments` — m_k = |Σ L e^{ikθ}| / Σ L over segments: 0 for an
  isotropic network, 1 when every segment has the same direction modulo 2π/k.  m4 is
  the imprint of a square grid, m6 of a triangular one, m2 of one preferred direction.
* :func:`isotropic_moments` — the same moments of the same network with each crack
  (chain) rotated by an independent random angle: the null distribution.
* :func:`tortuosity` — length-weighted mean path/chord of the chains; and
  :func:`turning_rate` — Σ |turning angle| / Σ length (radians per mesh unit), the
  jaggedness the α of Eq. 14 controls.
* :func:`junction_angles`, :func:`t_junction_share` — the three angles between the
  branches at every degree-3 junction; "T-like" (one ≥ 150°, the two others within
  90 ± 30°) is the signature of sequential cracking (Goehring et al., Soft Matter 2010).
* :func:`length_share_within` — share of crack length within an angle of given
  reference directions (grain, radius, a boundary's normal).

On a periodic domain (a tile, :mod:`sim.periodic`) the points are wrapped into the cell;
the measures that take differences of points accept ``period=(Lx, Ly)`` and use the
minimum image, so a crack crossing the tile's border is one crack (``SimResult.period``).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from .periodic import min_image

T_JUNCTION_STRAIGHT_DEG = 150.0  #: the through-going pair of a T is at least this straight
T_JUNCTION_SIDE_DEG = (60.0, 120.0)  #: and the branch meets it within 90 ± 30°


def crack_graph(result) -> tuple[np.ndarray, np.ndarray]:
    """The crack graph of a :class:`sim.SimResult`.

    Returns
    -------
    points : (P, 3) float64 — positions of the crack root vertices (both sides of a crack
        share one root, so the graph is the crack lines, not their two lips).
    edges : (E, 2) int64 — crack edges as indices into ``points``, in the record's order.
    """
    roots = np.asarray(result.crack_roots, np.int64).reshape(-1, 2)
    if roots.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros((0, 2), np.int64)
    used, edges = np.unique(roots, return_inverse=True)
    return np.asarray(result.positions, np.float64)[used], edges.reshape(-1, 2).astype(np.int64)


def segments(points: np.ndarray, edges: np.ndarray, period=None
             ) -> tuple[np.ndarray, np.ndarray]:
    """(E, d) unit directions and (E,) lengths of the crack edges (zero-length edges get a
    zero direction; minimum-image edges with ``period``)."""
    d = min_image(points[edges[:, 1]] - points[edges[:, 0]], period)
    L = np.linalg.norm(d, axis=1)
    return d / np.where(L > 0, L, 1.0)[:, None], L


def _adjacency(edges: np.ndarray) -> dict[int, list[tuple[int, int]]]:
    """vertex → [(neighbour, edge index)] in edge order (deterministic)."""
    adj: dict[int, list[tuple[int, int]]] = defaultdict(list)
    for e, (a, b) in enumerate(edges.tolist()):
        adj[a].append((b, e))
        adj[b].append((a, e))
    return adj


def chains(edges: np.ndarray) -> list[tuple[list[int], list[int]]]:
    """Split the graph into chains: maximal paths whose inner vertices have degree 2.

    Returns a list of ``(vertices, edge_indices)``; a chain runs between two vertices of
    degree ≠ 2 (ends, junctions) or is a closed loop (first vertex repeated at the end).
    Every edge belongs to exactly one chain.
    """
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    adj = _adjacency(edges)
    used = np.zeros(edges.shape[0], bool)
    out = []

    def walk(v, w, e):
        verts, es = [v, w], [e]
        used[e] = True
        while len(adj[verts[-1]]) == 2:
            (x, ex), (y, ey) = adj[verts[-1]]
            nxt, en = (x, ex) if not used[ex] else (y, ey)
            if used[en]:
                break
            used[en] = True
            verts.append(nxt)
            es.append(en)
        return verts, es

    for v in sorted(adj):
        if len(adj[v]) == 2:
            continue
        for w, e in adj[v]:
            if not used[e]:
                out.append(walk(v, w, e))
    for e in range(edges.shape[0]):  # what is left are closed loops of degree-2 vertices
        if not used[e]:
            a, b = edges[e].tolist()
            out.append(walk(a, b, e))
    return out


def planar_angles(directions: np.ndarray, reference: np.ndarray | None = None,
                  normal: np.ndarray | None = None) -> np.ndarray:
    """(E,) signed angle (radians) of each direction from a reference direction, measured
    about ``normal`` (both (3,) or (E, 3); default: the x axis about +z, i.e. the angle in
    the xy plane).  Directions are projected onto the plane normal to ``normal``."""
    d = np.asarray(directions, np.float64)
    if d.shape[1] == 2:
        d = np.column_stack([d, np.zeros(d.shape[0])])
    ref = np.broadcast_to(np.asarray((1.0, 0.0, 0.0) if reference is None else reference,
                                     np.float64), d.shape)
    n = np.broadcast_to(np.asarray((0.0, 0.0, 1.0) if normal is None else normal, np.float64),
                        d.shape)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    r = ref - np.sum(ref * n, axis=1, keepdims=True) * n
    r = r / np.maximum(np.linalg.norm(r, axis=1, keepdims=True), 1e-300)
    s = np.cross(n, r)
    return np.arctan2(np.sum(d * s, axis=1), np.sum(d * r, axis=1))


def orientation_moments(angles: np.ndarray, lengths: np.ndarray, ks=(2, 4, 6)) -> dict[int, float]:
    """Length-weighted circular moments m_k = |Σ L e^{ikθ}| / Σ L of segment angles θ.

    Parameters
    ----------
    angles : (E,) float — segment angles (radians; a line's two directions differ by π,
        which every even k ignores).
    lengths : (E,) float — segment lengths (weights).
    ks : the orders (even integers).
    """
    th = np.asarray(angles, np.float64)
    L = np.asarray(lengths, np.float64)
    tot = L.sum()
    if tot <= 0:
        return {k: 0.0 for k in ks}
    return {k: float(abs(np.sum(L * np.exp(1j * k * th))) / tot) for k in ks}


def isotropic_moments(angles: np.ndarray, lengths: np.ndarray, groups: np.ndarray,
                      ks=(2, 4, 6), draws: int = 200, seed: int = 0) -> dict[int, np.ndarray]:
    """The null distribution of :func:`orientation_moments`: each group of segments (a
    crack chain, ``groups`` (E,) int) rotated by its own uniform random angle, ``draws``
    times.  Returns k → (draws,) moments."""
    rng = np.random.default_rng(seed)
    g = np.asarray(groups, np.int64)
    n = int(g.max()) + 1 if g.size else 0
    out = {k: np.empty(draws) for k in ks}
    for i in range(draws):
        th = np.asarray(angles) + rng.uniform(0, 2 * np.pi, n)[g]
        m = orientation_moments(th, lengths, ks)
        for k in ks:
            out[k][i] = m[k]
    return out


def chain_index(n_edges: int, chain_list) -> np.ndarray:
    """(E,) the chain each edge belongs to (from :func:`chains`)."""
    idx = np.full(n_edges, -1, np.int64)
    for c, (_, es) in enumerate(chain_list):
        idx[es] = c
    return idx


def chain_points(points: np.ndarray, verts, period=None) -> np.ndarray:
    """(k, d) the points of a chain, unwrapped along it with ``period`` (each step at its
    minimum image), so a chain crossing a tile's border is contiguous."""
    p = np.asarray(points, np.float64)[verts]
    if period is None or p.shape[0] < 2:
        return p
    steps = min_image(np.diff(p, axis=0), period)
    return np.concatenate([p[:1], p[:1] + np.cumsum(steps, axis=0)])


def tortuosity(points: np.ndarray, chain_list, min_edges: int = 2, period=None) -> float:
    """Length-weighted mean of path length / chord over open chains of at least
    ``min_edges`` edges (closed loops and zero chords are skipped); 1 for straight cracks.
    NaN when no chain qualifies."""
    num = den = 0.0
    for verts, es in chain_list:
        if len(es) < min_edges or verts[0] == verts[-1]:
            continue
        p = chain_points(points, verts, period)
        path = float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
        chord = float(np.linalg.norm(p[-1] - p[0]))
        if chord > 0:
            num += path * (path / chord)
            den += path
    return num / den if den > 0 else float("nan")


def turning_rate(points: np.ndarray, chain_list, period=None) -> float:
    """Σ |turning angle| at the inner vertices of every chain / Σ chain length (radians
    per mesh unit): how jagged the cracks are, independent of how long they grow."""
    turn = length = 0.0
    for verts, _ in chain_list:
        p = chain_points(points, verts, period)
        d = np.diff(p, axis=0)
        L = np.linalg.norm(d, axis=1)
        length += float(L.sum())
        if d.shape[0] < 2:
            continue
        u = d / np.where(L > 0, L, 1.0)[:, None]
        c = np.clip(np.sum(u[1:] * u[:-1], axis=1), -1.0, 1.0)
        turn += float(np.arccos(c).sum())
    return turn / length if length > 0 else float("nan")


def _branch_direction(points, adj, v, w, e, reach, period=None):
    """Unit direction from junction v along the branch starting with edge (v, w), to the
    first point at least ``reach`` away along it (or the branch's last point)."""
    prev, cur, s = v, w, 0.0
    seen = {e}
    acc = min_image(points[w] - points[v], period)  # unwrapped offset from v
    s += float(np.linalg.norm(acc))
    while s < reach and len(adj[cur]) == 2:
        (x, ex), (y, ey) = adj[cur]
        nxt, en = (x, ex) if ex not in seen else (y, ey)
        if en in seen:
            break
        seen.add(en)
        step = min_image(points[nxt] - points[cur], period)
        s += float(np.linalg.norm(step))
        acc = acc + step
        prev, cur = cur, nxt
    d = points[cur] - points[v] if period is None else acc
    n = np.linalg.norm(d)
    return d / n if n > 0 else d


def junction_angles(points: np.ndarray, edges: np.ndarray, reach: float,
                    normals: np.ndarray | None = None, period=None) -> np.ndarray:
    """(J, 3) angles (degrees, each row sorted descending, summing to 360) between the
    three branches of every degree-3 junction, measured about the surface normal.

    Parameters
    ----------
    points, edges : the crack graph.
    reach : each branch's direction is taken to the point this far along it (mesh units;
        a few edge lengths smooths the mesh's zig-zag).
    normals : (P, 3) surface normals at the points (default +z: a planar network).
    period : (Lx, Ly) of a periodic domain, or None.
    """
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    adj = _adjacency(edges)
    P = np.asarray(points, np.float64)
    if P.shape[1] == 2:
        P = np.column_stack([P, np.zeros(P.shape[0])])
    rows = []
    for v in sorted(adj):
        if len(adj[v]) != 3:
            continue
        n = np.array((0.0, 0.0, 1.0)) if normals is None else np.asarray(normals[v], np.float64)
        dirs = np.array([_branch_direction(P, adj, v, w, e, reach, period) for w, e in adj[v]])
        th = np.sort(planar_angles(dirs, _any_perp(n), n))
        gaps = np.degrees(np.diff(np.concatenate([th, th[:1] + 2 * np.pi])))
        rows.append(np.sort(gaps)[::-1])
    return np.array(rows).reshape(-1, 3)


def _any_perp(n: np.ndarray) -> np.ndarray:
    a = np.array((1.0, 0.0, 0.0)) if abs(n[0]) < 0.9 else np.array((0.0, 1.0, 0.0))
    return np.cross(n, a)


def t_junction_share(angles: np.ndarray) -> float:
    """Share of junctions that are T-like: the largest angle ≥ 150° and both others
    within 90 ± 30° (rows of :func:`junction_angles`).  NaN with no junction."""
    a = np.asarray(angles).reshape(-1, 3)
    if a.shape[0] == 0:
        return float("nan")
    lo, hi = T_JUNCTION_SIDE_DEG
    t = (a[:, 0] >= T_JUNCTION_STRAIGHT_DEG) & (a[:, 1] >= lo) & (a[:, 1] <= hi) \
        & (a[:, 2] >= lo) & (a[:, 2] <= hi)
    return float(t.mean())


def line_angle_deg(directions: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """(E,) unsigned angle (degrees, 0–90) between line directions and reference lines
    ((3,) or (E, 3))."""
    ref = np.broadcast_to(np.asarray(reference, np.float64), np.shape(directions))
    ref = ref / np.maximum(np.linalg.norm(ref, axis=1, keepdims=True), 1e-300)
    c = np.abs(np.sum(np.asarray(directions) * ref, axis=1))
    return np.degrees(np.arccos(np.clip(c, 0.0, 1.0)))


def length_share_within(directions: np.ndarray, lengths: np.ndarray, reference: np.ndarray,
                        degrees: float, mask: np.ndarray | None = None) -> float:
    """Share of crack length (of the segments in ``mask``) whose line is within
    ``degrees`` of the reference lines.  NaN with no length."""
    L = np.asarray(lengths, np.float64)
    sel = np.ones(L.shape[0], bool) if mask is None else np.asarray(mask, bool)
    tot = L[sel].sum()
    if tot <= 0:
        return float("nan")
    near = line_angle_deg(directions, reference) <= degrees
    return float(L[sel & near].sum() / tot)


def degrees_of(edges: np.ndarray, n_points: int) -> np.ndarray:
    """(P,) number of crack edges at each point."""
    return np.bincount(np.asarray(edges, np.int64).ravel(), minlength=n_points)


def concat_graphs(graphs) -> tuple[np.ndarray, np.ndarray]:
    """One graph from several (``[(points, edges), …]``, e.g. runs with different seeds):
    points stacked, edges offset; chains, moments and shares then pool over the runs."""
    pts, eds, off = [], [], 0
    for p, e in graphs:
        p = np.asarray(p, np.float64)
        pts.append(p)
        eds.append(np.asarray(e, np.int64).reshape(-1, 2) + off)
        off += p.shape[0]
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 2), np.int64)
    return np.concatenate(pts), np.concatenate(eds)


def angles_to_axis(points: np.ndarray, edges: np.ndarray, axis, center=(0.0, 0.0, 0.0)
                   ) -> np.ndarray:
    """(E,) signed angle (radians) of each segment from ``axis``, measured in the surface
    of a body of revolution about that axis (the surface normal taken radial from the
    axis through ``center``): 0 along the axis, ±π/2 around it (a hoop)."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    d, _ = segments(points, edges)
    mid = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]]) - np.asarray(center, np.float64)
    radial = mid - np.outer(mid @ a, a)
    return planar_angles(d, a, radial)


def angles_to_meridian(points: np.ndarray, edges: np.ndarray, axis, center=(0.0, 0.0, 0.0)
                       ) -> np.ndarray:
    """(E,) signed angle (radians) of each segment from the meridian through it on a
    sphere about ``center`` (the surface normal taken radial from the centre; the
    meridian is ``axis`` projected onto the tangent plane): 0 along a meridian, ±π/2
    along a parallel.  :func:`angles_to_axis` on a sphere projects onto the tangent plane
    of a cylinder instead, which stretches every direction towards the parallels by
    1/cos(latitude): an isotropic pattern then shows ⟨cos 2θ⟩ = (c − 1)/(c + 1),
    c = cos(latitude) (−0.07 at 30°, −0.22 at 50°)."""
    a = np.asarray(axis, np.float64)
    a = a / np.linalg.norm(a)
    d, _ = segments(points, edges)
    mid = 0.5 * (points[edges[:, 0]] + points[edges[:, 1]]) - np.asarray(center, np.float64)
    return planar_angles(d, a, mid)


def closed_end_share(edges: np.ndarray, n_points: int, on_boundary: np.ndarray) -> float:
    """Share of crack ends that end on another crack or on a boundary: of the points where
    a crack stops (degree 1, or any point on a boundary), those on a boundary — a crack
    that ends on another crack makes a junction (degree ≥ 3), not an end.  NaN without
    ends; 1.0 for a finished network (§5)."""
    deg = degrees_of(edges, n_points)
    ends = deg == 1
    n = int(ends.sum())
    if n == 0:
        return float("nan")
    return float((ends & np.asarray(on_boundary, bool)).sum() / n)
