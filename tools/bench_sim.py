"""Benchmark of the simulation core; prints one ``name: value`` line per figure.

    python tools/bench_sim.py            # full sizes (75k kernels, 19,602-triangle mud)
    python tools/bench_sim.py --quick    # tiny sizes, for a smoke test

Figures (best of ``--repeat`` runs, after JIT warm-up):

* ``relax_ms_per_step_75k`` — one relaxation step (Eqs. 4–9) on a 75,272-triangle plane;
* ``separation_ms_75k`` — one separation-tensor pass (Eq. 3) on the same mesh;
* ``mud_19602_sim_s`` — uniform shrinkage on the paper's Fig. 11 mesh size (19,602
  triangles), default parameters, until it stops by itself;
* ``mud_19602_events``, ``mud_19602_rounds``, ``mud_19602_relax_steps`` — what that run did;
* ``events_per_s`` — crack events per second of that run;
* ``crack_insert_us_per_event`` — time in crack insertion (topology edits) per event.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, primitives  # noqa: E402
from sim import relax, separation  # noqa: E402


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def kernels(cells: int, repeat: int) -> dict[str, float]:
    pos, faces = primitives.plane(cells, rng=1)
    m = CrackMesh(pos, faces)
    n = m.n_vertices
    m.stress[:, 0] = 1.0
    m.stress[:, 1] = 0.6
    g = np.zeros((n, 3))
    disp = np.zeros((n, 3))
    steps = 50
    relax.relax_steps(m.faces, m.W, m.stress, m.fixed, n, 0.05, 1, None, g, disp)
    t_relax = best_of(lambda: relax.relax_steps(m.faces, m.W, m.stress, m.fixed, n, 0.05, steps,
                                                None, g, disp), repeat) / steps
    zeta, lam = np.empty((n, 6)), np.empty(n)

    def sep():
        separation.separation_tensors(m.faces, m.W, m.stress, n, m.kappa, None, m.residual,
                                      zeta, lam, -np.inf)

    sep()
    t_sep = best_of(sep, repeat)
    k = f"{m.n_faces // 1000}k"
    return {f"relax_ms_per_step_{k}": 1e3 * t_relax, f"separation_ms_{k}": 1e3 * t_sep}


def mud(cells: int, repeat: int) -> dict[str, float]:
    params = SimParams()
    field = [UniformShrinkage(1.0, jitter=0.05)]
    warm = Simulation(CrackMesh(*primitives.plane(6, rng=1)), 1)
    warm.run(params, field)  # JIT warm-up of every kernel on the path
    loop = sys.modules["sim.simulate"]  # its crack_node is wrapped to time insertions
    best = None
    for _ in range(repeat):
        pos, faces = primitives.plane(cells, rng=1)
        s = Simulation(CrackMesh(pos, faces), 1)
        rounds = [0]
        insert = [0.0]
        orig_queue, orig_crack = s._queue, loop.crack_node

        def queue(lam, p):
            rounds[0] += 1
            return orig_queue(lam, p)

        def timed_crack(*a, **kw):
            t = time.perf_counter()
            out = orig_crack(*a, **kw)
            insert[0] += time.perf_counter() - t
            return out

        s._queue = queue
        loop.crack_node = timed_crack
        t = time.perf_counter()
        s.run(params, field)
        dt = time.perf_counter() - t
        loop.crack_node = orig_crack  # the wrapper itself costs ~1 µs per event
        if best is None or dt < best[0]:
            best = (dt, s.n_events, rounds[0], s.n_steps, insert[0])
    dt, ev, rounds, steps, ins = best
    k = 2 * cells * cells
    return {f"mud_{k}_sim_s": dt, f"mud_{k}_events": ev, f"mud_{k}_rounds": rounds,
            f"mud_{k}_relax_steps": steps, "events_per_s": ev / dt,
            "crack_insert_us_per_event": 1e6 * ins / max(ev, 1)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    ap.add_argument("--repeat", type=int, default=3)
    a = ap.parse_args(argv)
    kcells, mcells = (20, 12) if a.quick else (194, 99)  # 194 → 75,272; 99 → 19,602
    figures = {**kernels(kcells, a.repeat), **mud(mcells, a.repeat)}
    for name, value in figures.items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
