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
    direction: np.ndarray  # unit 3-vector from v
    vertex: int = -1  # snap target, or −1 for a split
    face: int = -1
    a: int = -1
    b: int = -1
    t: float = 0.0


def _angle(u: np.ndarray, w: np.ndarray) -> float:
    c = float(np.dot(u, w) / (np.linalg.norm(u) * np.linalg.norm(w)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x)


def find_candidates(mesh: CrackMesh, v: int, normal: np.ndarray, policy: CrackPolicy,
                    ) -> list[_Candidate]:
    """Crossings of the plane (v, normal) with v's fan, after θ₁ and area snapping."""
    P = mesh._pos
    pv = P[v]
    edges = mesh.vertex_edges(v)  # neighbour → number of faces on the actual edge
    min_area = policy.min_area_fraction * mesh.mean_input_area
    cands: list[_Candidate] = []

    def vertex_ok(z: int) -> bool:
        # cracking along (v, z) needs an interior, not yet cracked edge
        return edges.get(z, 0) == 2 and not mesh.is_crack_edge(v, z)

    for f in mesh.vf[v]:
        fv = mesh._faces[f]
        k = int(np.nonzero(fv == v)[0][0])
        a, b = int(fv[(k + 1) % 3]), int(fv[(k + 2) % 3])
        da, db = P[a] - pv, P[b] - pv
        sa, sb = float(np.dot(normal, da)), float(np.dot(normal, db))
        la, lb = float(np.linalg.norm(da)), float(np.linalg.norm(db))
        on_a, on_b = abs(sa) <= ON_PLANE_TOL * la, abs(sb) <= ON_PLANE_TOL * lb
        if on_a or on_b:
            for z, on, d in ((a, on_a, da), (b, on_b, db)):
                if on and vertex_ok(z):
                    cands.append(_Candidate(_unit(d), vertex=z))
            continue
        if sa * sb > 0.0:
            continue
        t = sa / (sa - sb)
        d = da + t * (db - da)
        ta, tb = _angle(d, da), _angle(d, db)
        snap = -1
        if min(ta, tb) < policy.snap_edge_deg:
            snap = a if ta <= tb else b
        else:
            # every face on the crossed edge (neighbour, crack twins) is split at t
            on_edge = mesh.edge_faces.get(mesh.edge_key(a, b), ())
            smallest = min(mesh.face_area_now(g) for g in on_edge) * min(t, 1.0 - t)
            if smallest < min_area:
                snap = a if t < 0.5 else b
        if snap >= 0:
            if vertex_ok(snap):
                cands.append(_Candidate(_unit(P[snap] - pv), vertex=snap))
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


def choose_targets(mesh: CrackMesh, v: int, normal: np.ndarray, policy: CrackPolicy,
                   ) -> list[_Candidate]:
    """Apply θ₂ (no back-cracking) and the one-way / two-way rule to the candidates."""
    cands = find_candidates(mesh, v, normal, policy)
    if not cands:
        return []
    pv = mesh._pos[v]
    bnd = mesh.boundary_neighbours(v)
    bdirs = [(_unit(mesh._pos[z] - pv), mesh.is_crack_edge(v, z)) for z in bnd]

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
        if len(cands) <= 2:
            if len(cands) == 2 and _angle(cands[0].direction, cands[1].direction) < policy.snap_crack_deg:
                return cands[:1]
            return cands
        best, pair = -1.0, (0, 1)
        for i in range(len(cands)):
            for j in range(i + 1, len(cands)):
                ang = _angle(cands[i].direction, cands[j].direction)
                if ang > best:
                    best, pair = ang, (i, j)
        return [cands[pair[0]], cands[pair[1]]]
    # one way: farthest from every boundary edge at v
    def clearance(c: _Candidate) -> float:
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
