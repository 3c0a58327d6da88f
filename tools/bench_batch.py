"""Batch throughput on a Dask cluster: the same small manifest (8 built-in-asset jobs at
128², 4,000 simulated triangles) on 1 and on 2 single-threaded worker processes
(NUMBA_NUM_THREADS=1), through ``run_batch(scheduler=…)`` — the ``--scheduler`` code
path.  The clusters are started before the clock and warmed (imports, numba caches), so
the figures are the jobs' wall time (one untimed run first).  Best of ``--repeat`` runs,
alternating 1 and 2 workers; the 1-minute load average is printed because the machine
may be shared.

    python tools/bench_batch.py [--quick] [--repeat N]

Prints one ``name: value`` line per figure.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.app.batch import run_batch  # noqa: E402
from baker.app.batch_exec import WORKER_ENV  # noqa: E402

PRESETS = ["mud", "wood-grain", "mud-jagged", "crackle-glaze"]


def manifest(folder: Path, quick: bool) -> Path:
    res, tris = (64, 1500) if quick else (128, 4000)
    text = 'formats = ["glb"]\n'
    for name in (["a"] if quick else ["a", "b"]):
        presets = PRESETS[:2] if quick else PRESETS
        text += (f'[[asset]]\nname = "{name}"\npresets = {presets!r}\nseed = {ord(name)}\n'
                 f'set = ["bake.resolution={res}", "bake.sim_triangles={tris}"]\n')
    path = folder / "bench.toml"
    path.write_text(text.replace("'", '"'))
    return path


def _warm() -> None:
    """Imports only: the GL context must be made in the task thread that uses it (a
    context made here, in the worker's event-loop thread, is not current there)."""
    import baker.app.batch_job  # noqa: F401
    import baker.pipeline.bake  # noqa: F401


def _cluster(n_workers: int):
    from distributed import Client, LocalCluster

    os.environ.update(WORKER_ENV)
    cluster = LocalCluster(n_workers=n_workers, threads_per_worker=1, processes=True,
                           dashboard_address=None, env=dict(WORKER_ENV),
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    client.run(_warm)
    return cluster, client


def timed(man: Path, folder: Path, repeat: int, warm: bool
          ) -> tuple[dict[int, float], dict[int, float], int]:
    """Best wall time of the batch on 1 and on 2 workers; the two clusters stay up side by
    side (an idle one costs nothing) and the runs alternate 1, 2, 1, 2, … so that a change
    in the machine's load falls on both."""
    clusters = {n: _cluster(n) for n in (1, 2)}
    best, jobs = {1: float("inf"), 2: float("inf")}, 0
    busy = {1: 0.0, 2: 0.0}
    try:
        for n, (cluster, _) in clusters.items():
            if warm:   # every worker loads numba's caches and makes its context
                run_batch(man, scheduler=cluster.scheduler_address,
                          out=str(folder / f"warm-{n}"), report=False)
        for r in range(repeat):
            for n, (cluster, _) in clusters.items():
                t = time.perf_counter()
                rep = run_batch(man, scheduler=cluster.scheduler_address,
                                out=str(folder / f"out-{n}-{r}"))
                wall = time.perf_counter() - t
                if wall < best[n]:
                    best[n] = wall
                    busy[n] = sum(e["seconds"] for e in rep.entries)
                if rep.failed:
                    raise SystemExit(f"bench: {rep.failed} jobs failed: "
                                     f"{[e['error'] for e in rep.entries if e['error']]}")
                jobs = rep.baked
    finally:
        for cluster, client in clusters.values():
            client.close()
            cluster.close()
    return best, busy, jobs


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 tiny jobs, no warm-up run (smoke test)")
    ap.add_argument("--repeat", type=int, default=2)
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="crackbake-bench-batch-") as tmp:
        folder = Path(tmp)
        man = manifest(folder, a.quick)
        best, busy, jobs = timed(man, folder, a.repeat, not a.quick)
        one, two = best[1], best[2]
    print(f"jobs: {jobs}")
    print(f"batch_1_worker_s: {one:.2f}")
    print(f"batch_2_workers_s: {two:.2f}")
    print(f"batch_2_over_1: {two / one:.3f}")
    # the jobs' own seconds summed over the best run: ≈ workers × wall when every worker
    # was busy all along (then slower jobs on 2 workers mean the cores were shared)
    print(f"batch_1_worker_job_s_sum: {busy[1]:.2f}")
    print(f"batch_2_workers_job_s_sum: {busy[2]:.2f}")
    print(f"loadavg_1min: {os.getloadavg()[0]:.2f}")
    print(f"cpu_count: {os.cpu_count()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
