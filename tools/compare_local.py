"""Local (active-set) vs global relaxation: the crack statistics, side by side.

    python tools/compare_local.py                      # 19,602 and 304,200 triangles, 3 seeds
    python tools/compare_local.py --cells 99 --tol 0.01 0.03 --seeds 1 2 3
    python tools/compare_local.py --quick              # tiny sizes (smoke test)

The issue-13 setup: ``simulate`` with ``SimParams(alpha=0.85, toughness=0.95)`` and
``UniformShrinkage(1.0, jitter=0.05)`` on ``primitives.plane(cells, rng=1)``.  For every
mesh size, every tolerance (``None`` = the global kernels) and every seed it runs the
loop and measures the network with :mod:`sim.network`: total crack length, tortuosity,
T-junction share, orientation moments m2/m4/m6; it prints one ``name: value`` line per
figure — per seed, the seed mean, and for each tolerance the relative difference of the
means from the global mode (``…_rel`` for lengths and tortuosity, ``…_pts`` for the
T share in percentage points, ``…_diff`` for the moments) — plus wall time, events and
the work counters of :mod:`sim.active` (a tolerance's name writes its point as ``p``:
``tol0p01``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, network, primitives  # noqa: E402

STATS = ("length", "tortuosity", "t_share", "m2", "m4", "m6")


def network_stats(res, edge_length: float) -> dict[str, float]:
    """The issue's measures of one :class:`sim.SimResult` (lengths in mesh units)."""
    pts, e = network.crack_graph(res)
    d, L = network.segments(pts, e)
    ch = network.chains(e)
    mom = network.orientation_moments(network.planar_angles(d), L)
    ang = network.junction_angles(pts, e, reach=3.0 * edge_length)
    return {"length": float(L.sum()), "tortuosity": network.tortuosity(pts, ch),
            "t_share": network.t_junction_share(ang), "m2": mom[2], "m4": mom[4], "m6": mom[6]}


def run(cells: int, tol, seed: int) -> dict[str, float]:
    mesh = CrackMesh(*primitives.plane(cells, rng=1))
    sim = Simulation(mesh, seed)
    t = time.perf_counter()
    sim.run(SimParams(alpha=0.85, toughness=0.95, active_tol=tol),
            [UniformShrinkage(1.0, jitter=0.05)])
    out = network_stats(sim.result(), mesh.mean_edge_length)
    out["sim_s"] = time.perf_counter() - t
    out["events"] = sim.n_events
    loc = sim._local
    out["node_updates_per_step"] = (loc.node_updates / max(sim.n_steps, 1)) if loc else mesh.n_vertices
    return out


def pooled(rows: list[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]}


def compare(global_stats: dict[str, float], local_stats: dict[str, float]) -> dict[str, float]:
    """Differences of local from global: relative (length, tortuosity − 1), points (T
    share), absolute (moments)."""
    g, c = global_stats, local_stats
    return {"length_rel": c["length"] / g["length"] - 1.0,
            "tortuosity_rel": (c["tortuosity"] - g["tortuosity"]) / g["tortuosity"],
            "t_share_pts": 100.0 * (c["t_share"] - g["t_share"]),
            "m2_diff": c["m2"] - g["m2"], "m4_diff": c["m4"] - g["m4"], "m6_diff": c["m6"] - g["m6"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[99, 390])
    ap.add_argument("--tol", type=float, nargs="+", default=None,
                    help="tolerances to compare with the global mode (default: 0.01)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    a = ap.parse_args(argv)
    tols = a.tol if a.tol is not None else [0.01]
    cells = [12] if a.quick else a.cells
    seeds = a.seeds[:1] if a.quick else a.seeds
    for tol in [None] + tols:  # JIT warm-up of both paths
        Simulation(CrackMesh(*primitives.plane(6, rng=1)), 1).run(SimParams(active_tol=tol),
                                                                    [UniformShrinkage(1.0)])
    for c in cells:
        k = 2 * c * c
        means = {}
        for tol in [None] + tols:
            name = "global" if tol is None else "tol" + f"{tol:g}".replace(".", "p")
            rows = [run(c, tol, s) for s in seeds]
            for s, r in zip(seeds, rows):
                for key, v in r.items():
                    print(f"{name}_{k}_seed{s}_{key}: {v:.4g}")
            means[name] = pooled(rows)
            for key, v in means[name].items():
                print(f"{name}_{k}_mean_{key}: {v:.4g}")
            if tol is not None:
                for key, v in compare(means["global"], means[name]).items():
                    print(f"{name}_{k}_vs_global_{key}: {v:.4g}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
