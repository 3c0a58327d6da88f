"""Benchmark of every built-in preset at each quality tier; prints one ``name: value`` line
per figure.

    python tools/bench_tiers.py                    # draft, default and paper tiers
    python tools/bench_tiers.py --tiers paper --only mud,crackle-glaze --repeat 3
    python tools/bench_tiers.py --quick            # draft tier of two presets (a smoke test)

For each preset and tier, a bake of the preset's built-in asset in memory
(:func:`baker.app.api.bake_asset`, seed 1: simulation, post-processing, rasterisation,
maps; no files): ``<preset>_<tier>_s`` (best of ``--repeat``), ``<preset>_<tier>_simulate_s``
(the simulation stage of that bake), ``<preset>_<tier>_sim_triangles`` and
``<preset>_<tier>_events``.  One warm-up bake at a tiny size first (JIT, GL context).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.app.api import bake_asset  # noqa: E402
from baker.app.presets import list_presets  # noqa: E402

TIERS = ("draft", "default", "paper")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tiers", default=",".join(TIERS), help="comma-separated tiers")
    ap.add_argument("--only", help="comma-separated presets (default: every built-in one)")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--quick", action="store_true", help="draft tier of two presets")
    a = ap.parse_args(argv)
    names = [n for n, _ in list_presets()]
    if a.quick:
        names, tiers = ["mud", "crackle-glaze"], ["draft"]
    else:
        names = a.only.split(",") if a.only else names
        tiers = a.tiers.split(",")
    bake_asset(None, "mud", overrides=["bake.resolution=64", "bake.sim_triangles=1500"])
    for name in names:
        for tier in tiers:
            over = [] if tier == "default" else [f"quality={tier}"]
            if a.quick:
                over += ["bake.resolution=128", "bake.sim_triangles=2000"]
            best, baked = float("inf"), None
            for _ in range(max(a.repeat, 1)):
                t = time.perf_counter()
                baked = bake_asset(None, name, overrides=over, seed=1)
                best = min(best, time.perf_counter() - t)
            res = baked.result
            key = f"{name}_{tier}"
            print(f"{key}_s: {best:.2f}", flush=True)
            print(f"{key}_simulate_s: {res.timings['simulate']:.2f}")
            print(f"{key}_sim_triangles: {res.sim.faces.shape[0]}")
            print(f"{key}_events: {res.sim.n_events}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
