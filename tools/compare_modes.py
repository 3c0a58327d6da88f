"""Relaxation modes side by side: the crack statistics of each against the paper's loop.

    python tools/compare_modes.py                                   # 19,602 and 304,200 triangles, 3 seeds
    python tools/compare_modes.py --cells 99 --mode integrator=chebyshev active_tol=0.01
    python tools/compare_modes.py --mode integrator=chebyshev,damping=2 --seeds 1 2 3
    python tools/compare_modes.py --quick                           # tiny sizes (smoke test)

The issue-13 setup: ``simulate`` with ``SimParams(alpha=0.85, toughness=0.95)`` and
``UniformShrinkage(1.0, jitter=0.05)`` on ``primitives.plane(cells, rng=1)``.  A mode is
a comma-separated list of ``SimParams`` overrides (``integrator=chebyshev,damping=2``,
``active_tol=0.01``); the reference is the global forward-Euler loop
(``integrator=euler``, ``active_tol`` None).  For every mesh size, mode and seed it runs
the loop and measures the network with :mod:`sim.network`: total crack length,
tortuosity, T-junction share, orientation moments m2/m4/m6; it prints one
``name: value`` line per figure — per seed, the seed mean, and for each mode the
difference of the means from the reference (``…_rel`` for lengths and tortuosity,
``…_pts`` for the T share in percentage points, ``…_diff`` for the moments) — plus
wall and CPU time, events and force evaluations.  A mode's name is its overrides with
``=`` and ``,`` dropped and a point written ``p`` (``integratorchebyshev_damping2``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, network, primitives  # noqa: E402

from bench_sim import parse_mode  # noqa: E402  (tools/ is the script's folder)

def network_stats(res, edge_length: float) -> dict[str, float]:
    """The issue's measures of one :class:`sim.SimResult` (lengths in mesh units)."""
    pts, e = network.crack_graph(res)
    d, L = network.segments(pts, e)
    ch = network.chains(e)
    mom = network.orientation_moments(network.planar_angles(d), L)
    ang = network.junction_angles(pts, e, reach=3.0 * edge_length)
    return {"length": float(L.sum()), "tortuosity": network.tortuosity(pts, ch),
            "t_share": network.t_junction_share(ang), "m2": mom[2], "m4": mom[4], "m6": mom[6]}


def mode_name(spec: str) -> str:
    return spec.replace("=", "").replace(",", "_").replace(".", "p").replace("-", "m") or "default"


def run(cells: int, mode: dict, seed: int) -> dict[str, float]:
    mesh = CrackMesh(*primitives.plane(cells, rng=1))
    sim = Simulation(mesh, seed)
    t, c = time.perf_counter(), time.process_time()
    sim.run(SimParams(alpha=0.85, toughness=0.95, **mode), [UniformShrinkage(1.0, jitter=0.05)])
    out = network_stats(sim.result(), mesh.mean_edge_length)
    out["sim_s"] = time.perf_counter() - t
    out["cpu_s"] = time.process_time() - c
    out["events"] = sim.n_events
    out["euler_steps"] = sim.n_steps
    out["evaluations"] = sim.n_evaluations
    return out


def pooled(rows: list[dict[str, float]]) -> dict[str, float]:
    return {k: float(np.nanmean([r[k] for r in rows])) for k in rows[0]}


def compare(global_stats: dict[str, float], local_stats: dict[str, float]) -> dict[str, float]:
    """Differences of a mode from the reference: relative (length, tortuosity), points
    (T share), absolute (moments)."""
    g, c = global_stats, local_stats
    return {"length_rel": c["length"] / g["length"] - 1.0,
            "tortuosity_rel": (c["tortuosity"] - g["tortuosity"]) / g["tortuosity"],
            "t_share_pts": 100.0 * (c["t_share"] - g["t_share"]),
            "m2_diff": c["m2"] - g["m2"], "m4_diff": c["m4"] - g["m4"], "m6_diff": c["m6"] - g["m6"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, nargs="+", default=[99, 390])
    ap.add_argument("--mode", nargs="+", default=["integrator=chebyshev"],
                    help="SimParams overrides to compare with the forward-Euler loop")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    a = ap.parse_args(argv)
    # the reference is named, not the default: SimParams' integrator is "auto"
    modes = {"euler": parse_mode("integrator=euler"), **{mode_name(s): parse_mode(s) for s in a.mode}}
    cells = [12] if a.quick else a.cells
    seeds = a.seeds[:1] if a.quick else a.seeds
    for mode in modes.values():  # JIT warm-up
        Simulation(CrackMesh(*primitives.plane(6, rng=1)), 1).run(SimParams(**mode),
                                                                    [UniformShrinkage(1.0)])
    for c in cells:
        k = 2 * c * c
        means = {}
        for name, mode in modes.items():
            rows = [run(c, mode, s) for s in seeds]
            for s, r in zip(seeds, rows):
                for key, v in r.items():
                    print(f"{name}_{k}_seed{s}_{key}: {v:.4g}")
            means[name] = pooled(rows)
            for key, v in means[name].items():
                print(f"{name}_{k}_mean_{key}: {v:.4g}")
            if name != "euler":
                for key, v in compare(means["euler"], means[name]).items():
                    print(f"{name}_{k}_vs_euler_{key}: {v:.4g}")
            sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
