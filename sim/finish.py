"""Finishing cracks after the simulation (Iben & O'Brien 2009, §5).

"After stopping the simulation, we finish cracks by setting the separation tensor of the
crack tip's vertex to its residual tensor […] We then crack the mesh as before,
including the relaxation step."  Tips are the vertices the loop tracked plus those of
the second kind, found by the paper's test: two crack boundary edges with more than 270°
of material between them (where two cracks met during growth).

Each round cracks every tip whose one-ring no earlier tip of the round touched, one way,
along the plane of its residual's eigenvector (or, for a tip without a residual, along
the bisector of its material angle: the direction the crack was heading), hands the same
residual to the new tip, and relaxes ``relax_time_per_event`` per round (all tips advance
one edge at once, like one event) so the accumulated displacement (Eq. 15) includes the
finishing cracks.  A tip is done when its
crack reaches another crack or a boundary, or when no admissible direction exists.
"""

from __future__ import annotations

import math

import numpy as np

from .crack import crack_node
from .mesh import CRACK, CrackMesh
from .separation import sym3_eigenvector, sym3_max_eigenvalue
from .simulate import SimParams, Simulation

TIP_ANGLE_DEG = 270.0  #: §5: a reflex angle above this between crack edges is a tip


def material_angle(mesh: CrackMesh, v: int) -> float:
    """Sum of the corner angles of v's faces (degrees): 360 inside, 180 on a straight edge."""
    faces = mesh.faces
    pos = mesh.positions
    L = mesh.period
    x0, y0, z0 = pos[v].tolist()
    total = 0.0
    for f in mesh.vf[v]:  # per fan corner on floats: a fan has ~6 faces (numpy's call cost)
        fv = faces[f].tolist()
        k = fv.index(v)
        ax, ay, az = pos[fv[(k + 1) % 3]].tolist()
        bx, by, bz = pos[fv[(k + 2) % 3]].tolist()
        ax, ay, az, bx, by, bz = ax - x0, ay - y0, az - z0, bx - x0, by - y0, bz - z0
        if L is not None:  # minimum image (sim.periodic)
            ax -= L[0] * round(ax / L[0])
            ay -= L[1] * round(ay / L[1])
            bx -= L[0] * round(bx / L[0])
            by -= L[1] * round(by / L[1])
        na = math.sqrt(ax * ax + ay * ay + az * az)
        nb = math.sqrt(bx * bx + by * by + bz * bz)
        c = (ax * bx + ay * by + az * bz) / (na * nb)
        total += math.degrees(math.acos(max(-1.0, min(1.0, c))))
    return total


def is_corner_tip(mesh: CrackMesh, v: int) -> bool:
    """§5's second kind of tip: two crack boundary edges with > 270° of material between."""
    bn = mesh.boundary_neighbours(v)
    return (len(bn) == 2 and all(mesh.is_crack_edge(v, z) for z in bn)
            and material_angle(mesh, v) > TIP_ANGLE_DEG)


def find_tips(mesh: CrackMesh, candidates=None) -> list[int]:
    """Tracked tips plus corner tips (:func:`is_corner_tip`) among ``candidates`` (all
    crack vertices by default), in increasing vertex order."""
    found = set(mesh.tips)
    if candidates is None:
        candidates = np.nonzero(mesh.flags & CRACK)[0].tolist()
    found.update(v for v in candidates if v not in found and is_corner_tip(mesh, v))
    return sorted(found)


def _heading_normal(mesh: CrackMesh, v: int) -> np.ndarray | None:
    """Plane normal that continues the crack at tip v along its material bisector."""
    bn = mesh.boundary_neighbours(v)
    if len(bn) != 2:
        return None
    d = [mesh.offset(v, z) / np.linalg.norm(mesh.offset(v, z)) for z in bn]
    back = d[0] + d[1]  # points into the opening (toward the crack)
    if np.linalg.norm(back) < 1e-9:  # a straight slit's tip: both edges coincide
        back = d[0]
    heading = -back / np.linalg.norm(back)
    nv = mesh.normals()[mesh.vf[v]].sum(axis=0)
    n = np.cross(nv, heading)
    ln = np.linalg.norm(n)
    return None if ln < 1e-12 else n / ln


def finish_cracks(sim: Simulation, params: SimParams, max_events: int | None = None) -> int:
    """Propagate every crack tip until it ends on a crack or a boundary (§5).

    Parameters
    ----------
    sim : the simulation after its passes (its mesh is cracked further in place).
    params : θ₁, θ₂, area limit and ``relax_time_per_event`` are used.
    max_events : safety limit on finishing events (default: the number of faces).

    Returns the number of finishing events.
    """
    m = sim.mesh
    limit = m.n_faces if max_events is None else max_events
    pass_index = max(sim.n_passes - 1, 0)
    events = 0
    dead: set[int] = set()
    dt = sim._dt(params.dt_safety)
    sim._steps_left = params.max_relax_steps
    tips = find_tips(m)  # a full scan once; afterwards only where cracks changed the mesh
    while events < limit:
        tips = [v for v in tips if v not in dead]
        if not tips:
            break
        done = 0
        changed: set[int] = set()
        for v in tips:
            if events >= limit:
                break
            if any(f in m.dirty_faces for f in m.vf[v]):
                continue  # a neighbour cracked this round: retry next round
            res = m.residual[v].copy()
            lam = sym3_max_eigenvalue(res)
            normal = sym3_eigenvector(res, lam) if lam > 0 else _heading_normal(m, v)
            out = None if normal is None else crack_node(
                m, v, normal, 0.0, 0.0, params.policy, sim.n_events + 1, sim.time, pass_index)
            if out is None:
                dead.add(v)
                continue
            for w in out.new_tips:  # continue in the last known direction
                m._residual[w] = res
            sim.n_events += 1
            events += 1
            done += 1
        if done == 0 and all(v in dead for v in tips):
            break
        if m.dirty_faces:
            changed = np.unique(m.faces[np.fromiter(m.dirty_faces, np.int64)]).tolist()
        crackv = [u for u in changed if m.flags[u] & CRACK]
        tips = find_tips(m, crackv + [v for v in tips if v not in m.tips])
        m.update_geometry()
        # every tip advanced one edge at once: one event's relaxation per round
        sim._relax_for(params.relax_time_per_event, dt, False)
    return events
