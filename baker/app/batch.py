"""Batch bakes from a TOML manifest (:mod:`.batch_manifest`): every (asset × preset) is one
independent, resumable :class:`Job` writing ``<out>/<preset>/<asset>/`` — the same folder
``crackbake bake`` writes — through the Python API (:func:`.api.bake_asset`,
:func:`.api.write_asset`).

Each job bakes into a hidden temporary folder beside its destination and renames it into
place; then it writes ``<dest>/.crackbake-job.json`` with the hash of its inputs (input
bytes or "builtin", the fully resolved preset, formats, profile, seed, asset name, tool
version).  A re-run skips a job whose destination holds that hash and whose asset
manifest's files all exist with their recorded SHA-256; it removes hidden folders left
by a killed run.  A failing job (unreadable input, bad preset, any exception) is recorded
with its one-line error and the others go on.  ``<out>/batch_report.json`` lists every
job in manifest order × preset order.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from baker.formats.atomic import write_text
from baker.formats.records import sha256
from baker.pipeline.load import InputError

from .batch_manifest import BatchManifest, ManifestError, read_manifest
from .preset_schema import Preset, PresetError

__all__ = ["BatchReport", "Job", "ManifestError", "run_batch"]

JOB_FILE = ".crackbake-job.json"
JOB_FORMAT = "crackbake.batch-job/1"
REPORT_NAME = "batch_report.json"
REPORT_FORMAT = "crackbake.batch-report/1"
LOCK_NAME = ".crackbake-batch.lock"


@dataclass(frozen=True)
class Job:
    """One (asset × preset) bake of a batch.

    ``index``: position in the report; ``entry``: its ``[[asset]]`` table; ``input``: the
    mesh file or None (built-in asset); ``asset``, ``preset_name``: the destination's
    folder names; ``dest``: ``<out>/<preset_name>/<asset>``; ``preset``: the resolved
    preset (None when it could not be loaded); ``hash``: of everything the output depends
    on (None when the input cannot be read, so the job always re-runs); ``error``: why the
    job cannot even start, else None; ``tile``: a tileable material (``bake --tile``).
    """

    index: int
    entry: int
    input: Path | None
    asset: str
    preset_name: str
    dest: Path
    formats: tuple[str, ...]
    profile: str
    seed: int
    preset: Preset | None
    hash: str | None
    error: str | None = None
    tile: bool = False


@dataclass(frozen=True)
class BatchReport:
    """``entries``: one dict per job (the rows of ``batch_report.json``), in manifest
    order × preset order; counts of each status; where the report was written."""

    entries: list[dict]
    failed: int
    skipped: int
    baked: int
    report_path: Path


# --------------------------------------------------------------------------- planning

def _hash(doc: dict) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode("utf-8")).hexdigest()


def _one_line(e: BaseException) -> str:
    text = " ".join(str(e).split())
    if isinstance(e, (InputError, PresetError, ManifestError)) and text:
        return text
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _safe_component(s: str) -> bool:
    return bool(s) and s not in (".", "..") and not s.startswith(".") and "/" not in s \
        and "\\" not in s and "\0" not in s


def plan(man: BatchManifest, out: Path) -> list[Job]:
    """Every (asset × preset) job; a job that cannot even be set up (bad preset, bad name,
    duplicate destination) carries its ``error``."""
    from .api import tool_version
    from .presets import apply_overrides, to_toml

    version = tool_version()
    base = man.path.parent
    jobs: list[Job] = []
    seen: dict[Path, int] = {}
    for i, a in enumerate(man.assets):
        try:
            in_hash = sha256(a.input) if a.input is not None else "builtin"
        except OSError:
            in_hash = None  # the job's load_mesh reports the problem in its own words
        for spec in a.presets:
            is_file = spec.lower().endswith(".toml")
            folder = Path(spec).stem if is_file else spec
            preset, error = None, None
            try:
                preset = apply_overrides(str(base / spec) if is_file else spec, list(a.overrides))
                folder = preset.name
            except Exception as e:  # noqa: BLE001 — any preset problem fails this job only
                error = _one_line(e)
            name = a.name or (a.input.stem if a.input is not None
                              else preset.asset_name if preset is not None else folder)
            dest = out / folder / name
            if error is None:
                for what, s in (("asset name", name), ("preset name", folder)):
                    if not _safe_component(s):
                        error = (f"{what} {s!r}: expected a folder name (not empty, no '/' "
                                 "or '\\', not starting with '.')")
                        break
            if error is None and a.tile and preset.tile_refusal():
                error = preset.tile_refusal()
            if error is None and dest in seen:
                error = (f"destination {folder}/{name} is also written by job "
                         f"{seen[dest] + 1}; give the asset a distinct name")
            h = None
            if error is None:
                seen[dest] = len(jobs)
                if in_hash is not None:
                    what = {"input": in_hash, "preset": to_toml(preset),
                            "formats": list(man.formats), "profile": man.profile,
                            "seed": a.seed, "name": name, "tool_version": version}
                    h = _hash({**what, "tile": True} if a.tile else what)
            jobs.append(Job(len(jobs), i, a.input, name, folder, dest, man.formats, man.profile,
                            a.seed, preset, h, error, a.tile))
    return jobs


# --------------------------------------------------------------------------- running

def _outputs(dest: Path, manifest_name: str, verify: bool) -> list[dict] | None:
    """The files of the asset manifest (path relative to ``dest``, role, sha256); None
    when ``verify`` and some file is missing or differs."""
    try:
        doc = json.loads((dest / manifest_name).read_text(encoding="utf-8"))
        out = [{"path": f["path"], "role": f["role"], "sha256": f["sha256"]}
               for f in doc["files"]]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if verify:
        for f in out:
            p = dest / f["path"]
            if not p.is_file() or sha256(p) != f["sha256"]:
                return None
    return out


def _complete_job(job: Job) -> dict | None:
    """The job file of the job's destination when it records the job's hash and every
    output is intact."""
    try:
        done = json.loads((job.dest / JOB_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(done, dict) or done.get("hash") != job.hash or \
            not isinstance(done.get("manifest"), str):
        return None
    outputs = _outputs(job.dest, done["manifest"], verify=True)
    return None if outputs is None else {**done, "outputs": outputs}


def run_job(job: Job) -> dict:
    """Run one job (in this process or a worker): bake, write into place, then the job
    file.  Never raises for a failed bake: returns ``{"error": one line}``."""
    from .api import bake_asset, write_asset

    t0 = time.perf_counter()
    try:
        baked = bake_asset(job.input, job.preset, seed=job.seed, name=job.asset,
                           tile=job.tile)
        written = write_asset(baked, job.dest, formats=job.formats, profile=job.profile)
        res = baked.result
        record = {"manifest": written.manifest.name, "crack_events": int(res.sim.n_events),
                  "crack_edges": int(res.sim.crack_roots.shape[0]),
                  "warnings": list(res.warnings)}
        if job.hash is not None:
            write_text(job.dest / JOB_FILE, json.dumps(
                {"format": JOB_FORMAT, "hash": job.hash, **record}, sort_keys=True,
                indent=1) + "\n")
        return {**record, "error": None, "seconds": time.perf_counter() - t0}
    except Exception as e:  # noqa: BLE001 — every job is independent
        return {"error": _one_line(e), "seconds": time.perf_counter() - t0}


def _clean(out: Path, folders: set[str]) -> None:
    """Remove what a killed run left: hidden folders beside destinations, temp reports."""
    for f in folders:
        d = out / f
        if not d.is_dir():
            continue
        for child in d.iterdir():
            if child.name.startswith(".") and child.is_dir() and not child.is_symlink():
                shutil.rmtree(child, ignore_errors=True)
    for child in out.glob(f".{REPORT_NAME}.*.tmp"):
        try:
            child.unlink()
        except OSError:
            pass


def _lock(out: Path):
    """An exclusive lock on ``out`` for the run (another batch on the same folder would
    have its temporary folders removed by this one's clean-up)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover — not POSIX
        return None
    fh = open(out / LOCK_NAME, "a+")  # noqa: SIM115 — held for the whole run
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.close()
        raise ManifestError(f"{out}: another crackbake batch is writing this folder") from None
    return fh


def _row(job: Job, r: dict, out_dir: Path) -> dict:
    return {"asset": job.asset, "preset": job.preset_name,
            "input": str(job.input) if job.input else None, "status": r["status"],
            "error": r["error"], "dest": job.dest.relative_to(out_dir).as_posix(),
            "seconds": round(float(r.get("seconds", 0.0)), 3), "hash": job.hash,
            "seed": job.seed, "crack_events": r.get("crack_events"),
            "crack_edges": r.get("crack_edges"), "manifest": r.get("manifest"),
            "outputs": r.get("outputs") or []}


def _run_all(todo: list[Job], jobs: int, finish) -> None:
    if jobs == 1 or len(todo) <= 1:
        for j in todo:
            finish(j, run_job(j))
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=min(jobs, len(todo)),
                             mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = {pool.submit(run_job, j): j for j in todo}
        for fut in as_completed(futures):
            try:
                r = fut.result()
            except Exception as e:  # noqa: BLE001 — a worker died (BrokenProcessPool)
                r = {"error": f"worker process failed: {_one_line(e)}", "seconds": 0.0}
            finish(futures[fut], r)


def run_batch(manifest_path, *, jobs: int = 1, quiet: bool = True,
              out: str | None = None) -> BatchReport:
    """Run every (asset × preset) job of a batch manifest (module docstring).

    ``jobs``: worker processes (``ProcessPoolExecutor``, spawn; each creates its own EGL
    context lazily); 1 runs in this process.  ``out`` overrides the manifest's ``out``
    (relative to the current folder; the manifest's is relative to the manifest).
    Logs one line per job and one summary line unless ``quiet``.  Raises
    :class:`ManifestError` for an unreadable or invalid manifest; a failing job is
    recorded in the report, never raised.
    """
    from .api import tool_version

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ManifestError(f"jobs: expected an integer ≥ 1, got {jobs!r}")
    man = read_manifest(manifest_path)
    out_dir = (Path(out) if out is not None
               else man.path.parent / (man.out or "crackbake-out")).resolve()

    def log(msg: str) -> None:
        if not quiet:
            print(f"crackbake: {msg}", file=sys.stderr, flush=True)

    out_dir.mkdir(parents=True, exist_ok=True)
    lock = _lock(out_dir)
    try:
        todo_plan = plan(man, out_dir)
        _clean(out_dir, {j.preset_name for j in todo_plan if _safe_component(j.preset_name)})
        results: dict[int, dict] = {}
        todo = []
        for j in todo_plan:
            t0 = time.perf_counter()
            if j.error is not None:
                results[j.index] = {"status": "failed", "error": j.error, "seconds": 0.0}
                continue
            done = _complete_job(j) if j.hash else None
            if done is not None:
                results[j.index] = {"status": "skipped", "error": None, **done,
                                    "seconds": time.perf_counter() - t0}
            else:
                todo.append(j)
        n = len(todo_plan)

        def finish(j: Job, r: dict) -> None:
            if r["error"] is None:
                r["status"] = "baked"
                r["outputs"] = _outputs(j.dest, r["manifest"], verify=False)
            else:
                r["status"] = "failed"
            results[j.index] = r
            log(f"[{len(results)}/{n}] {r['status']} {j.preset_name}/{j.asset}"
                + (f": {r['error']}" if r["error"] else f" in {r['seconds']:.1f} s"))

        log(f"{n} jobs: {sum(r['status'] == 'skipped' for r in results.values())} up to date, "
            f"{len(todo)} to bake into {out_dir}")
        _run_all(todo, jobs, finish)
        entries = [_row(j, results[j.index], out_dir) for j in todo_plan]
        counts = {s: sum(e["status"] == s for e in entries) for s in ("baked", "skipped",
                                                                      "failed")}
        report = out_dir / REPORT_NAME
        write_text(report, json.dumps(
            {"format": REPORT_FORMAT, "manifest": str(man.path), "out": str(out_dir),
             "tool_version": tool_version(), "jobs": entries, **counts},
            sort_keys=True, indent=1) + "\n")
        log(f"batch: {counts['baked']} baked, {counts['skipped']} skipped, {counts['failed']} "
            f"failed; report {report}")
        return BatchReport(entries, counts["failed"], counts["skipped"], counts["baked"], report)
    finally:
        if lock is not None:
            lock.close()

