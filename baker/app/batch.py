"""Batch bakes from a TOML manifest (:mod:`.batch_manifest`): every (asset × preset) is one
independent, resumable :class:`Job` writing ``<out>/<preset>/<asset>/`` — the same folder
``crackbake bake`` writes — through the Python API (:func:`.api.bake_asset`,
:func:`.api.write_asset`).

This module is the client: it plans the jobs, skips the finished ones, sends the rest as
:class:`~.batch_job.JobSpec` s (everything by value: the input and the files it names,
:mod:`.batch_inputs`) to wherever they run (:mod:`.batch_exec`: this process, local
processes or a Dask cluster — one code path), and places what comes back: the asset
folder's files (bytes checked against the worker's SHA-256) are written into a hidden
temporary folder beside the destination, with ``.crackbake-job.json`` (the hash of the
input bundle, the fully resolved preset, formats, profile, seed, asset name and tool
version, and the crack statistics), and renamed into place (with ``shared_fs`` the
worker writes the folder itself and this writes the job file).  A re-run skips a job
whose destination holds that hash and whose asset manifest's files all exist with their
recorded SHA-256; it removes hidden folders and temporary files left by a killed run.  A
failing job (unreadable input, bad preset, any exception, a worker that died twice) is
recorded with its one-line error and the others go on.  ``<out>/batch_report.json``
lists every job in manifest order × preset order, with where and how long it ran;
``<out>/batch_report.html`` (:mod:`.report_html`) shows it, with the images of
``<out>/batch_report_files/<preset>/<asset>/``.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from baker.formats.atomic import folder_via_temp, write_bytes, write_text
from baker.formats.records import sha256
from baker.pipeline.load import InputError

from .batch_exec import Where, run_jobs
from .batch_inputs import input_bundle
from .batch_job import JobSpec, preset_files
from .batch_manifest import BatchManifest, ManifestError, read_manifest
from .preset_schema import Preset, PresetError
from .report_html import IMAGE_NAMES, report_page

__all__ = ["BatchReport", "Job", "ManifestError", "run_batch"]

JOB_FILE = ".crackbake-job.json"
JOB_FORMAT = "crackbake.batch-job/1"
REPORT_NAME = "batch_report.json"
REPORT_FORMAT = "crackbake.batch-report/1"
LOCK_NAME = ".crackbake-batch.lock"
HTML_NAME = "batch_report.html"
REPORT_FILES = "batch_report_files"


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
            in_hash = input_bundle(a.input).digest() if a.input is not None else "builtin"
        except OSError:
            in_hash = None  # the job's load_mesh reports the problem in its own words
        except ManifestError as e:
            in_hash, entry_error = None, str(e)
        else:
            entry_error = None
        for spec in a.presets:
            is_file = spec.lower().endswith(".toml")
            folder = Path(spec).stem if is_file else spec
            preset, error = None, entry_error
            try:
                preset = apply_overrides(str(base / spec) if is_file else spec, list(a.overrides))
                folder = preset.name
            except Exception as e:  # noqa: BLE001 — any preset problem fails this job only
                error = _one_line(e)
            name = a.name or (a.input.stem if a.input is not None
                              else preset.asset_name if preset is not None else folder)
            dest = out / folder / name
            if error is None and folder == REPORT_FILES:
                error = f"preset name {folder!r}: reserved for the batch report's images"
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


def _clean(out: Path, folders: set[str]) -> None:
    """Remove what a killed run left: hidden folders beside destinations, temp reports."""
    for f in folders:
        d = out / f
        if not d.is_dir():
            continue
        for child in d.iterdir():
            if child.name.startswith(".") and child.is_dir() and not child.is_symlink():
                shutil.rmtree(child, ignore_errors=True)
    for child in [*out.glob(f".{REPORT_NAME}.*.tmp"), *out.glob(f".{HTML_NAME}.*.tmp"),
                  *out.glob(f"{REPORT_FILES}/*/*/.*.tmp")]:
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


# --------------------------------------------------------------------------- client side

def _spec(job: Job, bundles: dict, *, shared_fs: bool, report: bool) -> JobSpec:
    """The job by value (its input read into a bundle once per manifest entry)."""
    bundle = None
    if job.input is not None:
        if job.entry not in bundles:
            try:
                bundles[job.entry] = input_bundle(job.input)
            except (OSError, ManifestError):
                bundles[job.entry] = None   # the worker's loader names the problem
        bundle = bundles[job.entry]
    return JobSpec(job.index, job.asset, job.preset, job.formats, job.profile, job.seed,
                   bundle, str(job.input) if job.input is not None else None,
                   str(job.dest), shared_fs=shared_fs, report=report,
                   preset_files=preset_files(job.preset), tile=job.tile)


def _place(job: Job, r: dict, shared_fs: bool) -> None:
    """Write a finished job's files into ``job.dest`` (one folder renamed into place, its
    job file inside) — or, with ``shared_fs``, only the job file beside what the worker
    wrote.  Raises OSError/ValueError (the job then fails) when a file's bytes do not
    match the hash the worker sent."""
    doc = json.dumps({"format": JOB_FORMAT, "hash": job.hash, **r["record"]},
                     sort_keys=True, indent=1) + "\n"
    if shared_fs:
        if job.hash is not None:
            write_text(job.dest / JOB_FILE, doc)
        return
    with folder_via_temp(job.dest) as work:
        for rel, data, digest in r["files"]:
            if rel.startswith("/") or any(c in ("", ".", "..") for c in rel.split("/")):
                raise ValueError(f"{rel!r}: expected a path inside the asset folder")
            if hashlib.sha256(data).hexdigest() != digest:
                raise ValueError(f"{rel}: the bytes received do not match the worker's hash")
            p = work / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        if job.hash is not None:
            (work / JOB_FILE).write_text(doc, encoding="utf-8")


def _images(out_dir: Path, job: Job, images: dict[str, bytes] | None) -> dict[str, str]:
    """Write (or, for ``None``, remove) the job's report images under
    ``<out>/batch_report_files/<preset>/<asset>/``; returns name → path relative to out."""
    folder = out_dir / REPORT_FILES / job.preset_name / job.asset
    if images is None:
        shutil.rmtree(folder, ignore_errors=True)
        return {}
    folder.mkdir(parents=True, exist_ok=True)
    for name, data in images.items():
        write_bytes(folder / f"{name}.png", data)
    return existing_images(out_dir, job)


def existing_images(out_dir: Path, job: Job) -> dict[str, str]:
    folder = out_dir / REPORT_FILES / job.preset_name / job.asset
    return {n: (folder / f"{n}.png").relative_to(out_dir).as_posix()
            for n in IMAGE_NAMES if (folder / f"{n}.png").is_file()}


def _previous(out_dir: Path) -> dict[str, dict]:
    """Rows of the previous report by destination (timings and place of a skipped job)."""
    try:
        doc = json.loads((out_dir / REPORT_NAME).read_text(encoding="utf-8"))
        return {e["dest"]: e for e in doc["jobs"] if isinstance(e, dict) and "dest" in e}
    except (OSError, ValueError, KeyError, TypeError):
        return {}


def _row(job: Job, r: dict, out_dir: Path) -> dict:
    rec = r.get("record") or {}
    return {"asset": job.asset, "preset": job.preset_name,
            "input": str(job.input) if job.input else None, "status": r["status"],
            "error": r["error"], "dest": job.dest.relative_to(out_dir).as_posix(),
            "seconds": round(float(r.get("seconds", 0.0)), 3), "hash": job.hash,
            "seed": job.seed, "crack_events": rec.get("crack_events"),
            "crack_edges": rec.get("crack_edges"), "manifest": rec.get("manifest"),
            "stats": rec.get("stats"), "warnings": rec.get("warnings", []),
            "repairs": rec.get("repairs", {}), "timings": r.get("timings", {}),
            "where": r.get("where"), "started": r.get("started"),
            "images": r.get("images_written", {}), "outputs": r.get("outputs") or []}


def run_batch(manifest_path, *, jobs: int = 1, quiet: bool = True, out: str | None = None,
              scheduler: str | None = None, cluster: int | None = None,
              shared_fs: bool = False, report: bool = True) -> BatchReport:
    """Run every (asset × preset) job of a batch manifest (module docstring).

    Where the jobs run (:mod:`.batch_exec`): ``scheduler`` (a Dask scheduler address,
    ``tcp://host:port``), ``cluster`` (a Dask LocalCluster of that many worker
    processes), else ``jobs`` local worker processes (1: this process).  ``shared_fs``:
    the workers write the asset folders themselves (they see ``out`` at the same path);
    otherwise they return the files by content and this process writes them.
    ``report``: render each job's preview and thumbnails into ``batch_report.html``.
    ``out`` overrides the manifest's ``out`` (relative to the current folder; the
    manifest's is relative to the manifest).  Logs one line per job and one summary line
    unless ``quiet``.  Raises :class:`ManifestError` for an unreadable or invalid manifest
    or an unreachable scheduler; a failing job is recorded in the report, never raised.
    Ctrl-C cancels the jobs still running, writes the report (``cancelled`` rows) and
    re-raises: the next run resumes.
    """
    from .api import tool_version

    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise ManifestError(f"jobs: expected an integer ≥ 1, got {jobs!r}")
    if cluster is not None and (isinstance(cluster, bool) or not isinstance(cluster, int)
                                or cluster < 1):
        raise ManifestError(f"cluster: expected a number of workers ≥ 1, got {cluster!r}")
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
        previous = _previous(out_dir)
        results: dict[int, dict] = {}
        todo = []
        for j in todo_plan:
            t0 = time.perf_counter()
            if j.error is not None:
                results[j.index] = {"status": "failed", "error": j.error, "seconds": 0.0}
                continue
            done = _complete_job(j) if j.hash else None
            if done is not None:
                prev = previous.get(j.dest.relative_to(out_dir).as_posix(), {})
                same = prev.get("hash") == j.hash
                results[j.index] = {
                    "status": "skipped", "error": None, "outputs": done.pop("outputs"),
                    "record": done, "seconds": time.perf_counter() - t0,
                    "timings": prev.get("timings", {}) if same else {},
                    "where": prev.get("where") if same else None,
                    "started": prev.get("started") if same else None,
                    "images_written": existing_images(out_dir, j)}
            else:
                todo.append(j)
        n = len(todo_plan)
        by_index = {j.index: j for j in todo}

        def finish(spec: JobSpec, r: dict) -> None:
            j = by_index[spec.index]
            if r["error"] is None:
                try:   # images first: a placed job (skipped by the next run) has its images
                    r["images_written"] = _images(out_dir, j, r.get("images", {}))
                    _place(j, r, shared_fs)
                    r["outputs"] = _outputs(j.dest, r["record"]["manifest"], verify=False)
                except (OSError, ValueError) as e:
                    r["error"] = f"writing {j.dest}: {_one_line(e)}"
            r.pop("files", None)
            r.pop("images", None)
            r["status"] = "baked" if r["error"] is None else "failed"
            if r["error"] is not None:
                _images(out_dir, j, None)
            results[j.index] = r
            place = (r.get("where") or {}).get("worker", "local")
            log(f"[{len(results)}/{n}] {r['status']} {j.preset_name}/{j.asset}"
                + (f": {r['error']}" if r["error"] else f" in {r['seconds']:.1f} s on {place}"))

        where = Where(jobs=jobs, scheduler=scheduler, local=cluster)
        log(f"{n} jobs: {sum(r['status'] == 'skipped' for r in results.values())} up to date, "
            f"{len(todo)} to bake into {out_dir} ({where.kind})")
        bundles: dict[int, object] = {}
        specs = [_spec(j, bundles, shared_fs=shared_fs, report=report) for j in todo]
        bundles.clear()
        interrupted = None
        try:
            run_jobs(specs, where, finish, log)
        except KeyboardInterrupt as e:
            interrupted = e
            for j in todo:
                results.setdefault(j.index, {"status": "cancelled", "error": "cancelled (Ctrl-C)",
                                             "seconds": 0.0})
        entries = [_row(j, results[j.index], out_dir) for j in todo_plan]
        counts = {s: sum(e["status"] == s for e in entries) for s in ("baked", "skipped",
                                                                      "failed")}
        report_path = out_dir / REPORT_NAME
        doc = {"format": REPORT_FORMAT, "manifest": str(man.path), "out": str(out_dir),
               "tool_version": tool_version(), "where": where.kind, "jobs": entries, **counts}
        write_text(report_path, json.dumps(doc, sort_keys=True, indent=1) + "\n")
        write_text(out_dir / HTML_NAME, report_page(doc, title=f"crackbake batch: {man.path.name}"))
        if interrupted is not None:
            log(f"batch cancelled: {counts['baked']} baked, {counts['skipped']} skipped; the "
                "next run resumes")
            raise interrupted
        log(f"batch: {counts['baked']} baked, {counts['skipped']} skipped, {counts['failed']} "
            f"failed; report {report_path}, {out_dir / HTML_NAME}")
        return BatchReport(entries, counts["failed"], counts["skipped"], counts["baked"],
                           report_path)
    finally:
        if lock is not None:
            lock.close()
