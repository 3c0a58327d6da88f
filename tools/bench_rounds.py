"""How far the multi-crack rounds move the crack statistics from the paper's loop.

The paper (§3.1) cracks one node, relaxes, then re-evaluates every node.  The default
rounds (:mod:`sim.simulate`) crack several nodes per evaluation, on a stress field that
the others' cracks have not relieved yet; this measures what that does to the pattern:
uniform shrinkage (mud, Fig. 11) on ``primitives.plane(cells, rng=seed)``, the paper's
loop (``max_cracks_per_round=1``) against rounds at each ``--bands`` value, means over
``--seeds`` seeds.  Prints one ``name: value`` line per figure:

* ``paper_loop_s`` — mean wall time of one run of the paper's loop;
* ``band_<b>_length_ratio``, ``band_<b>_events_ratio``, ``band_<b>_cells_ratio`` — the
  rounds' mean crack length, event count and cell count over the paper loop's (``<b>``:
  the band in hundredths, 85 for 0.85);
* ``band_<b>_s`` — mean wall time of one run with rounds.

    python tools/bench_rounds.py                    # 20 seeds, 5,400 triangles
    python tools/bench_rounds.py --cells 99 --seeds 4   # the paper's 19,602-triangle mesh
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import CrackMesh, SimParams, UniformShrinkage, post, primitives, simulate  # noqa: E402


def run_stats(cells: int, seeds, **params) -> tuple[np.ndarray, float]:
    """Mean (crack length, events, cells) over ``seeds`` and the mean seconds per run."""
    rows, t0 = [], time.perf_counter()
    for seed in seeds:
        pos, faces = primitives.plane(cells, rng=seed)
        res = simulate(CrackMesh(pos, faces), SimParams(**params),
                       [UniformShrinkage(1.0, jitter=0.05)], seed=seed)
        rows.append((res.crack_length(), res.n_events, post.cells(res, return_count=True)[1]))
    return np.mean(rows, axis=0), (time.perf_counter() - t0) / len(seeds)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cells", type=int, default=50, help="plane cells per side")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--bands", default="0.5,0.85", help="comma-separated round_band values")
    args = ap.parse_args(argv)
    seeds = range(1, args.seeds + 1)
    run_stats(8, [1])  # JIT warm-up
    paper, t_paper = run_stats(args.cells, seeds, max_cracks_per_round=1)
    print(f"paper_loop_s: {t_paper:.3f}")
    for band in (float(b) for b in args.bands.split(",")):
        stats, t = run_stats(args.cells, seeds, round_band=band)
        for name, ratio in zip(("length", "events", "cells"), stats / paper):
            print(f"band_{round(band * 100)}_{name}_ratio: {ratio:.3f}")
        print(f"band_{round(band * 100)}_s: {t:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
