"""The cracking stage of a tile: an isotropic mesh of the flat torus (``sim.periodic``),
the passes and the finish (Iben & O'Brien 2009, §3–§5) with nothing in the simulation
knowing where the tile's border is."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from sim import SimResult, Simulation, finish_cracks, periodic

from .fields import AtlasBoundField
from .settings import BakeSettings, Pass


def simulate_tile(period: tuple[float, float], settings: BakeSettings, passes: Sequence[Pass],
                  seed: int, timings: dict[str, float], on_event=None
                  ) -> tuple[SimResult, float]:
    """Mesh the torus of ``period`` with ``settings.sim_triangles`` triangles, run the
    passes and finish.  Returns the crack record (``period`` set) and S's mean edge length
    h (world units); adds ``sim_mesh`` and ``simulate`` seconds to ``timings``.

    Fields bound to the atlas (images) are bound to the tile's UVs with the image repeated
    (``bind_atlas(..., wrap=True)``): the parameter mesh is the tile's cell, whose corners
    have UVs (0, 0) … (1, 1).
    """
    from .tile import tile_edge

    t = time.perf_counter()
    S = periodic.periodic_mesh(period, tile_edge(period, settings.sim_triangles), seed=seed)
    timings["sim_mesh"] = time.perf_counter() - t
    t = time.perf_counter()
    cm = periodic.crack_mesh(S, period)
    sim = Simulation(cm, seed)
    cell, cell_faces = periodic.cell_parameter_mesh(period)
    param_uv = (cell[:, :2] / np.asarray(period, np.float64))[cell_faces]  # (2, 3, 2)
    for p in passes:
        fields = [f.bind_atlas(param_uv, wrap=True) if isinstance(f, AtlasBoundField) else f
                  for f in p.fields]
        sim.run(p.params, fields, on_event, reset_stress=p.reset_stress)
    if settings.finish and passes:
        finish_cracks(sim, passes[-1].params)
    timings["simulate"] = time.perf_counter() - t
    return sim.result(), cm.mean_edge_length
