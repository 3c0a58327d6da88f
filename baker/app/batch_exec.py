"""Where batch jobs run: this process, a pool of local processes, or a Dask cluster —
behind one call, :func:`run_jobs`, so that planning, resuming, writing and the report
(:mod:`.batch`) are the same everywhere.  Every executor runs
:func:`.batch_job.run_job` on a :class:`~.batch_job.JobSpec` and hands each result to
the client's ``finish`` as it arrives.

Dask (``pip install 'crackbake[dask]'``): ``Where.scheduler`` connects to a running
scheduler; ``Where.local`` starts a ``LocalCluster`` of that many single-threaded worker
processes (``--jobs N`` is ``local = N`` when dask is installed, else a spawn process
pool).  Each task is submitted with ``retries=1``: an exception that escapes the job is
retried once.  A worker that dies mid-job is Dask's own resilience: the scheduler
re-runs the task elsewhere, and after ``distributed.scheduler.allowed-failures`` deaths
(1 for the clusters started here — retried once) the task fails with ``KilledWorker``,
which is reported as that job's error.  Ctrl-C (or any exception in the client)
cancels every task still queued or running before it propagates; finished jobs are
already in place, so the next run resumes.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Callable
from dataclasses import dataclass

from .batch_job import JobSpec, run_job
from .batch_manifest import ManifestError

#: Environment of the worker processes started here: one numba / BLAS thread each, so N
#: workers use N cores and not N × cores.
WORKER_ENV = {"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
              "MKL_NUM_THREADS": "1"}
#: How long to wait for a scheduler to answer, and for workers to appear, seconds.
CONNECT_TIMEOUT = 30


@dataclass(frozen=True)
class Where:
    """Where the jobs run: ``scheduler`` (a Dask scheduler address), or ``local`` (a
    LocalCluster of that many workers), or neither: ``jobs`` local processes (1: this
    process, no Dask needed)."""

    jobs: int = 1
    scheduler: str | None = None
    local: int | None = None

    @property
    def kind(self) -> str:
        if self.scheduler is not None:
            return "dask"
        if self.local is not None:
            return "local-cluster"
        if self.jobs == 1:
            return "serial"
        return "local-cluster" if _have_dask() else "pool"


def parse_cluster(text: str) -> int:
    """``local:N`` → N (≥ 1); ManifestError otherwise."""
    kind, _, n = text.partition(":")
    if kind != "local" or not n.isdigit() or int(n) < 1:
        raise ManifestError(f"--cluster: expected local:N with N ≥ 1, got {text!r}")
    return int(n)


def _have_dask() -> bool:
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def run_jobs(specs: list[JobSpec], where: Where, finish: Callable[[JobSpec, dict], None],
             log: Callable[[str], None] = lambda m: None) -> None:
    """Run every spec where ``where`` says, calling ``finish(spec, result)`` in the
    client as each result arrives (module notes)."""
    if not specs:
        return
    if where.scheduler is None and where.local is None:
        if where.jobs == 1 or len(specs) == 1:
            for s in specs:
                finish(s, run_job(s))
            return
        if not _have_dask():
            return _pool(specs, where.jobs, finish)
        where = Where(local=min(where.jobs, len(specs)))
    _dask(specs, where, finish, log)


def _pool(specs, jobs, finish) -> None:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from .batch import _one_line

    with ProcessPoolExecutor(max_workers=min(jobs, len(specs)),
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_job, s): s for s in specs}
        try:
            for fut in as_completed(futures):
                try:
                    r = fut.result()
                except Exception as e:  # noqa: BLE001 — a worker died (BrokenProcessPool)
                    r = {"error": f"worker process failed: {_one_line(e)}", "seconds": 0.0}
                finish(futures[fut], r)
        except BaseException:
            for f in futures:
                f.cancel()
            raise


def _client(where: Where, log):
    """(client, cluster or None) for ``where``; ManifestError when dask is missing or the
    scheduler does not answer."""
    if not _have_dask():
        raise ManifestError("--scheduler / --cluster need dask.distributed: "
                            "pip install 'crackbake[dask]'")
    import dask
    from distributed import Client, LocalCluster

    if where.scheduler is not None:
        try:
            client = Client(where.scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError) as e:
            raise ManifestError(f"--scheduler {where.scheduler}: no Dask scheduler answered "
                                f"({type(e).__name__}: {e})") from None
        log(f"scheduler {where.scheduler}: {len(client.scheduler_info()['workers'])} workers")
        return client, None
    # the spawned workers (and their nannies, which restart them) inherit WORKER_ENV before
    # numba starts; the client's own environment is put back afterwards, so that later
    # subprocesses of the caller keep their thread counts
    saved = {k: os.environ.get(k) for k in WORKER_ENV}
    os.environ.update(WORKER_ENV)
    try:
        with dask.config.set({"distributed.scheduler.allowed-failures": 1}):
            cluster = LocalCluster(n_workers=where.local, threads_per_worker=1,
                                   processes=True, dashboard_address=None,
                                   env=dict(WORKER_ENV), silence_logs=logging.ERROR)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    log(f"local cluster: {where.local} worker processes")
    return Client(cluster), cluster


def _dask(specs, where, finish, log) -> None:
    from distributed import as_completed

    from .batch import _one_line

    client, cluster = _client(where, log)
    futures = {}
    try:
        if where.scheduler is not None:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        for s in specs:
            key = f"crackbake-job-{s.index}-{s.preset.name}-{s.asset}-{os.getpid()}-{id(s):x}"
            futures[client.submit(run_job, s, key=key, retries=1, pure=False)] = s
        for fut in as_completed(futures):
            try:
                r = fut.result()
            except Exception as e:  # noqa: BLE001 — KilledWorker: died twice; or raised twice
                r = {"error": f"job failed on the cluster: {_one_line(e)}", "seconds": 0.0}
            finish(futures[fut], r)
            fut.release()
    except BaseException:
        client.cancel(list(futures), force=True)
        raise
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
