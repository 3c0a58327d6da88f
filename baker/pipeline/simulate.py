"""The cracking stages of a bake: mesh L into the simulation mesh S, lift S onto the
input, run the passes and finish the cracks (Iben & O'Brien 2009, §3–§5), then open the
gaps, build the side walls and curl the rims (§5, Eq. 15, Fig. 13).

Every S face lies in one L face (``face_param``) with exact barycentric corners
(``corner_bary``), so everything the simulation produces maps into L's atlas without a
search (docs/baker.md, "one shared parameterisation").
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sim import CrackMesh, SimResult, Simulation, finish_cracks, post
from sim.isomesh import isotropic_mesh
from sim.post.walls import Walls

from .fields import AtlasBoundField
from .load import LoadedMesh
from .output_mesh import OutputMesh
from .lift import lift
from .settings import BakeSettings, Pass

@dataclass(frozen=True)
class CrackedSurface:
    """What is drawn: ``positions`` (N, 3) of S after widening and curling, the curl
    lift ``curl_height`` (N,) (zeros without curling), the side ``walls`` (None for
    thin-line cracks or no crack), and ``openings`` (E,) the widest-gap opening of each
    crack edge (mesh units; zeros without widening)."""

    positions: np.ndarray
    curl_height: np.ndarray
    walls: Walls | None
    openings: np.ndarray


def _edge_for(positions: np.ndarray, faces: np.ndarray, n_triangles: int) -> float:
    """Edge length of equilateral triangles tiling the surface in ``n_triangles``."""
    p = positions[faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    return math.sqrt(4.0 * area / (math.sqrt(3.0) * n_triangles))


def simulate_on(L: OutputMesh, mesh: LoadedMesh, simplified: bool, settings: BakeSettings,
                passes: Sequence[Pass], seed: int, timings: dict[str, float],
                fixed_selector: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                on_event=None) -> tuple[SimResult, float]:
    """Mesh L into S (isotropic, conforming), lift it onto the input when simplified, run
    the passes and finish.  Returns the crack record and S's mean edge length h (mesh units); adds
    ``sim_mesh`` and ``simulate`` seconds to ``timings``."""
    t = time.perf_counter()
    # The simulation runs on the mesh centred and scaled to unit size (its relaxation
    # times, Δt and tolerances are in absolute units): a mesh at 1e-6 or 1e6 units
    # cracks as at unit size.  Results are scaled back to mesh units below.
    centre, size = _frame(L.positions)
    lpos = _to_unit(L.positions, centre, size)
    # an isotropic S (sim.isomesh): no preferred edge direction for cracks to follow
    S = isotropic_mesh(lpos, L.faces, _edge_for(lpos, L.faces, settings.sim_triangles))
    if simplified:
        ipos, ifaces = mesh.surface()
        spos = lift(S, _to_unit(ipos, centre, size), ifaces)
    else:
        spos = S.positions
    timings["sim_mesh"] = time.perf_counter() - t
    t = time.perf_counter()
    fixed = None if fixed_selector is None else fixed_selector(spos * size + centre, S.faces)
    cm = CrackMesh(spos, S.faces, face_param=S.face_param, corner_bary=S.corner_bary,
                   fixed=fixed, condition_input=True)  # simplification leaves slivers
    sim = Simulation(cm, seed)
    param_uv = L.uv[L.atlas_faces]  # fields that need the output atlas bind to it here
    for p in passes:
        fields = [f.bind_atlas(param_uv) if isinstance(f, AtlasBoundField) else f
                  for f in p.fields]
        sim.run(p.params, fields, on_event, reset_stress=p.reset_stress)
    if settings.finish and passes:
        finish_cracks(sim, passes[-1].params)
    timings["simulate"] = time.perf_counter() - t
    res = sim.result()
    res = dataclasses.replace(res, positions=res.positions * size + centre,
                              displacement=res.displacement * size)
    return res, cm.mean_edge_length * size


UNIT_GRID = 2.0**-40  #: normalised positions snap to this grid (× the mesh size)


def _to_unit(positions: np.ndarray, centre: np.ndarray, size: float) -> np.ndarray:
    """Positions in the unit frame, snapped to :data:`UNIT_GRID`: the rounding of the
    division (1 ulp, different at each scale) must not reach the simulation, whose crack
    order is chaotic.  The identity frame is left exact."""
    if size == 1.0 and not centre.any():
        return positions
    return np.round((positions - centre) / size / UNIT_GRID) * UNIT_GRID


def _frame(positions: np.ndarray) -> tuple[np.ndarray, float]:
    """Bounding-box centre (3,) and largest extent (1 for a point) of ``positions``; a
    unit-size mesh centred at the origin (every built-in asset) is left as it is."""
    lo, hi = positions.min(axis=0), positions.max(axis=0)
    ext = float((hi - lo).max())
    centre = 0.5 * (lo + hi)
    if ext == 1.0 and np.all(centre == 0.0):
        return np.zeros(3), 1.0
    return centre, (ext if ext > 0 else 1.0)


def post_process(res: SimResult, settings: BakeSettings, h: float) -> CrackedSurface:
    """Gap widening to ``max_gap · h`` (Eq. 15, shaped: :func:`sim.post.shaped_displacement`),
    walls up to ``wall_depth · h`` deep (in proportion to the local opening) and curling
    (Fig. 13) for ``mask_mode="gaps"``; nothing moves for thin-line cracks."""
    n_edges = res.crack_roots.shape[0]
    if settings.mask_mode != "gaps" or n_edges == 0:
        return CrackedSurface(res.positions, np.zeros(res.positions.shape[0]), None,
                              np.zeros(n_edges))
    # openings smooth along each crack and tapering at its tips, the outline held; walls
    # as deep as wall_depth where the gap is widest, shallower with it (closed at tips)
    shape = post.GapShape(min_fraction=settings.min_gap / settings.max_gap)
    wid = post.widen_to(res, settings.max_gap * h, shape=shape)
    walls = post.side_walls(res, wid, settings.wall_depth / settings.max_gap,
                            proportional=True)
    surface, curl_h = wid.positions, np.zeros(res.positions.shape[0])
    if settings.curl_lift > 0:
        c = post.curl(res, wid, settings.curl_lift, settings.curl_falloff, settings.curl_rings,
                      settings.curl_smooth)
        surface, curl_h = c.positions, c.height
    return CrackedSurface(surface, curl_h, walls, post.crack_openings(res, wid.positions))
