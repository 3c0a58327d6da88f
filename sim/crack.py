"""Crack insertion at a failing node (Iben & O'Brien 2009, §4.3, Fig. 10).

The crack plane through node ``v`` with normal ``n̂⁺`` is intersected with the triangles
around ``v``.  Each crossing of an edge opposite ``v`` is a *candidate* crack segment from
``v``; the policy below turns candidates into crack edges:

1. **Edge snapping (θ₁, Fig. 10 middle).**  A crossing within ``θ₁`` of an existing edge
   ``(v, a)`` uses that edge instead of splitting.  A crossing whose split would leave a
   piece smaller than ``min_area_fraction`` × the mean input area snaps to the nearer
   end point too — so every triangle the simulation makes has at least that area, by
   construction (the paper relies on β conditioning alone; we do both).
2. **Crack snapping (θ₂, Fig. 10 right).**  A candidate within ``θ₂`` of an existing crack
   edge at ``v`` is dropped: the crack is already there (no back-cracking).  Candidates
   along an open mesh boundary (within θ₁) are dropped as well.
3. **Directions.**  An interior node (no boundary edge at it) cracks both ways: the two
   candidates that are most nearly opposite.  A node on a boundary, a crack side or a
   crack tip cracks one way: the candidate farthest (in angle) from its boundary edges,
   which for a tip is the continuation straight ahead.
4. **Splitting.**  The crossed edge is split on every face that holds it (both sides of
   a crack when the crossed edge is itself a crack edge, keeping the sides matched), the
   new segment is recorded as a crack edge, and every vertex involved is separated into
   one copy per crack-bounded wedge (:meth:`sim.mesh.CrackMesh.separate`), so cracks are
   real free boundaries.
5. **Residual (Eq. 14).**  With ``v* = v⁺ − τ + c`` (``c`` the residual constant, 0.25 for
   glaze), every new crack tip receives the residual tensor ``α v* m(n̂⁺)``, added to its
   separation tensor until it cracks in turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .mesh import CrackMesh
from .periodic import min_image
from .separation import pack_outer

ON_PLANE_TOL = 1e-9  #: relative distance below which a vertex lies on the crack plane


@dataclass(frozen=True)
class CrackPolicy:
    """Geometric settings of crack insertion (angles in degrees)."""

    snap_edge_deg: float = 15.0  #: θ₁ of Fig. 10
    snap_crack_deg: float = 25.0  #: θ₂ of Fig. 10
    min_area_fraction: float = 0.02  #: smallest piece a split may leave, × mean input area


@dataclass
class _Candidate:
    direction: tuple  # unit 3-vector from v (plain floats: these are tiny and many)
    vertex: int = -1  # snap target, or −1 for a split
    face: int = -1
    a: int = -1
    b: int = -1
    t: float = 0.0


def _sub(p, q):
    return (p[0] - q[0], p[1] - q[1], p[2] - q[2])


def _dot(p, q):
    return p[0] * q[0] + p[1] * q[1] + p[2] * q[2]


def _unit(p):
    n = math.sqrt(_dot(p, p))
    return (p[0] / n, p[1] / n, p[2] / n)


def _angle(u, w) -> float:
    """Angle between two 3-vectors in degrees."""
    c = _dot(u, w) / math.sqrt(_dot(u, u) * _dot(w, w))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def _tri_area(P, f_vertices) -> float:
    a, b, c = (P[int(z)] for z in f_vertices)
    u, w = _sub(b, a), _sub(c, a)
    x = u[1] * w[2] - u[2] * w[1]
    y = u[2] * w[0] - u[0] * w[2]
    z = u[0] * w[1] - u[1] * w[0]
    return 0.5 * math.sqrt(x * x + y * y + z * z)


class _Points:
    """Vertex positions as tuples of floats, converted on first use (fast small math).

    On a periodic domain (:mod:`sim.periodic`) every point is returned at its minimum
    image relative to the node being cracked (``origin``): crack insertion only looks at
    the node's fan and the faces on the edges it crosses, all within a few edges of the
    node, so the unwrapped neighbourhood is exact and the border is never seen.
    """

    def __init__(self, pos: np.ndarray, period=None, origin: int = -1):
        self._pos = pos
        self._cache: dict[int, tuple] = {}
        self._period = period
        self._origin = pos[origin].copy() if period is not None else None

    @classmethod
    def around(cls, mesh: CrackMesh, v: int) -> "_Points":
        return cls(mesh._pos, mesh.period, v)

    def __getitem__(self, v: int) -> tuple:
        p = self._cache.get(v)
        if p is None:
            if self._period is None:
                p = tuple(self._pos[v].tolist())
            else:
                o = self._origin
                p = tuple((o + min_image(self._pos[v] - o, self._period)).tolist())
            self._cache[v] = p
        return p


MIN_TANGENT = 0.2  #: |n̂⁺ projected on the tangent plane| below this: no usable crack plane


def tangent_normal(mesh: CrackMesh, v: int, normal) -> np.ndarray | None:
    """n̂⁺ projected onto v's tangent plane and renormalised (None if nearly normal).

    On curved surfaces ζ (built from 3-D forces) can tilt n̂⁺ out of the tangent plane;
    a plane whose normal leans toward the surface normal may miss the fan on one side.
    Making the crack plane contain the vertex normal (mean of the face normals) keeps
    both crossings, and changes nothing on flat regions.  (A choice the paper leaves open.)
    """
    nv = mesh._normal[mesh.vf[v]].sum(axis=0)
    ln = math.sqrt(float(nv @ nv))
    n = np.asarray(normal, dtype=np.float64)
    if ln > 0:
        nv /= ln
        n = n - float(n @ nv) * nv
    t = math.sqrt(float(n @ n))
    if t < MIN_TANGENT:
        return None
    return n / t


def find_candidates(mesh: CrackMesh, v: int, normal, policy: CrackPolicy,
                    P: _Points | None = None) -> list[_Candidate]:
    """Crossings of the plane (v, normal) with v's fan, after θ₁ and area snapping."""
    P = P or _Points.around(mesh, v)
    n = tuple(float(x) for x in normal)
    pv = P[v]
    edges = mesh.vertex_edges(v)  # neighbour → number of faces on the actual edge
    min_area = policy.min_area_fraction * mesh.mean_input_area
    faces = mesh._faces
    cands: list[_Candidate] = []

    def vertex_ok(z: int) -> bool:
        # cracking along (v, z) needs an interior, not yet cracked edge
        return edges.get(z, 0) == 2 and not mesh.is_crack_edge(v, z)

    for f in mesh.vf[v]:
        f0, f1, f2 = faces[f].tolist()
        a, b = (f1, f2) if f0 == v else ((f2, f0) if f1 == v else (f0, f1))
        da, db = _sub(P[a], pv), _sub(P[b], pv)
        sa, sb = _dot(n, da), _dot(n, db)
        on_a = abs(sa) <= ON_PLANE_TOL * math.sqrt(_dot(da, da))
        on_b = abs(sb) <= ON_PLANE_TOL * math.sqrt(_dot(db, db))
        if on_a or on_b:
            for z, on, d in ((a, on_a, da), (b, on_b, db)):
                if on and vertex_ok(z):
                    cands.append(_Candidate(_unit(d), vertex=z))
            continue
        if sa * sb > 0.0:
            continue
        t = sa / (sa - sb)
        d = (da[0] + t * (db[0] - da[0]), da[1] + t * (db[1] - da[1]), da[2] + t * (db[2] - da[2]))
        ta, tb = _angle(d, da), _angle(d, db)
        snap = -1
        if min(ta, tb) < policy.snap_edge_deg:
            snap = a if ta <= tb else b
        else:
            # every face on the crossed edge (neighbour, crack twins) is split at t
            on_edge = mesh.edge_faces.get(mesh.edge_key(a, b), ())
            smallest = min(_tri_area(P, faces[g]) for g in on_edge) * min(t, 1.0 - t)
            if smallest < min_area:
                snap = a if t < 0.5 else b
        if snap >= 0:
            if vertex_ok(snap):
                cands.append(_Candidate(_unit(_sub(P[snap], pv)), vertex=snap))
        else:
            cands.append(_Candidate(_unit(d), face=f, a=a, b=b, t=t))
    # merge duplicates (same vertex, or directions closer than θ₁: prefer snapping)
    out: list[_Candidate] = []
    for c in sorted(cands, key=lambda c: 0 if c.vertex >= 0 else 1):
        if any((c.vertex >= 0 and c.vertex == o.vertex)
               or _angle(c.direction, o.direction) < policy.snap_edge_deg for o in out):
            continue
        out.append(c)
    return out


def choose_targets(mesh: CrackMesh, v: int, normal, policy: CrackPolicy) -> list[_Candidate]:
    """Apply θ₂ (no back-cracking) and the one-way / two-way rule to the candidates."""
    P = _Points.around(mesh, v)
    cands = find_candidates(mesh, v, normal, policy, P)
    if not cands:
        return []
    pv = P[v]
    bnd = mesh.boundary_neighbours(v)
    bdirs = [(_sub(P[z], pv), mesh.is_crack_edge(v, z)) for z in bnd]

    def blocked(c: _Candidate) -> bool:
        for d, is_crack in bdirs:
            lim = policy.snap_crack_deg if is_crack else policy.snap_edge_deg
            if _angle(c.direction, d) < lim:
                return True
        return False

    cands = [c for c in cands if not blocked(c)]
    if not cands:
        return []
    if not bnd:
        if len(cands) == 2 and _angle(cands[0].direction, cands[1].direction) < policy.snap_crack_deg:
            cands = cands[:1]
        if len(cands) == 1:
            # A single segment from an interior node is only a real free boundary when
            # its far end lies on a boundary or crack (which then separates); a slit with
            # two tips cannot be represented by duplicating vertices, so refuse it.
            c = cands[0]
            if c.vertex >= 0:
                reaches = bool(mesh.boundary_neighbours(c.vertex))
            else:
                reaches = len(mesh.faces_on_edge(c.a, c.b)) == 1
            return cands if reaches else []
        if len(cands) == 2:
            return cands
        best, pair = -1.0, (0, 1)
        for i in range(len(cands)):
            for j in range(i + 1, len(cands)):
                ang = _angle(cands[i].direction, cands[j].direction)
                if ang > best:
                    best, pair = ang, (i, j)
        return [cands[pair[0]], cands[pair[1]]]

    def clearance(c: _Candidate) -> float:  # one way: farthest from every boundary edge
        return min(_angle(c.direction, d) for d, _ in bdirs)

    return [max(cands, key=clearance)]


@dataclass(frozen=True)
class CrackOutcome:
    """What one crack event changed."""

    edges: list[int]  # crack-edge ids added
    endpoints: list[int]  # far end vertex of each new crack edge
    new_tips: list[int]


def crack_node(mesh: CrackMesh, v: int, normal: np.ndarray, excess: float, alpha: float,
               policy: CrackPolicy, event: int, time: float, pass_index: int = 0,
               ) -> CrackOutcome | None:
    """Crack node v along the plane with unit ``normal`` (§4.3).

    Parameters
    ----------
    excess : float — residual ``v* = v⁺ − τ (+ constant)`` handed to new tips (Eq. 14).
    alpha : float — Eq. 14's α ∈ [0, 1].

    Returns None when no admissible crack direction exists at v (nothing is changed).
    """
    normal = tangent_normal(mesh, v, normal)
    if normal is None:
        return None
    targets = choose_targets(mesh, v, normal, policy)
    if not targets:
        return None
    was_tip = {v} | {t.vertex for t in targets if t.vertex >= 0}
    was_tip = {u for u in was_tip if u in mesh.tips}
    interior_before: dict[int, bool] = {}
    endpoints: list[int] = []
    edges: list[int] = []
    touched: list[int] = [v]
    for tgt in targets:
        if tgt.vertex >= 0:
            w = tgt.vertex
            interior_before[w] = not mesh.boundary_neighbours(w)
        else:
            on_edge = mesh.edge_faces[mesh.edge_key(tgt.a, tgt.b)]
            interior = len(on_edge) == 2 and not mesh.is_crack_edge(tgt.a, tgt.b)
            new = mesh.split_edge(tgt.a, tgt.b, tgt.t, tgt.face)
            w = new[0]
            interior_before[w] = interior
            touched.extend(new[1:])
        edges.append(mesh.add_crack_edge(v, w, event, time, pass_index))
        endpoints.append(w)
        touched.append(w)
    for u in touched:
        mesh.separate(u)
    # crack tips: v is no longer one; an endpoint that was interior becomes one; an
    # endpoint that was a tip has now joined another crack.
    for u in was_tip:
        mesh.tips.pop(u, None)
        mesh._residual[u] = 0.0
    mesh._residual[v] = 0.0
    new_tips = []
    res = pack_outer(normal, alpha * max(excess, 0.0))
    for w in endpoints:
        if interior_before.get(w, False) and mesh.is_tip(w):
            mesh.tips[w] = None
            mesh._residual[w] = res
            new_tips.append(w)
    return CrackOutcome(edges=edges, endpoints=endpoints, new_tips=new_tips)
