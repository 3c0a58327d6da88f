"""Batch bakes from a TOML manifest: every (asset × preset) is one independent, resumable
job writing ``<out>/<preset>/<asset>/`` — the same folder ``crackbake bake`` writes.

    out = "baked"                 # relative to the manifest (run_batch(out=...) wins)
    formats = ["glb"]             # optional, default ["glb"]
    profile = "khronos"           # optional (also sets bake.normal_convention, as --profile)
    seed = 1                      # optional, default 1

    [[asset]]                     # no input: each preset's built-in asset
    presets = ["mud", "wood-grain"]

    [[asset]]
    input = "meshes/rock.obj"     # relative to the manifest
    name = "rock"                 # optional, default the file stem
    presets = ["mud", "my.toml"]  # names, or .toml paths relative to the manifest
    set = ["bake.resolution=256"] # optional per-entry overrides (as --set)
    seed = 7                      # optional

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
import os
import secrets
import shutil
import sys
import tempfile
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

JOB_FILE = ".crackbake-job.json"
JOB_FORMAT = "crackbake.batch-job/1"
REPORT_NAME = "batch_report.json"
REPORT_FORMAT = "crackbake.batch-report/1"
LOCK_NAME = ".crackbake-batch.lock"

_TOP_KEYS = ("out", "formats", "profile", "seed", "asset")
_ASSET_KEYS = ("input", "name", "presets", "set", "seed")


class ManifestError(ValueError):
    """The batch manifest is invalid: ``<file>: <key>: <what is allowed>``."""


@dataclass(frozen=True)
class BatchReport:
    """``entries``: one dict per job (the rows of ``batch_report.json``), in manifest
    order × preset order; counts of each status; where the report was written."""

    entries: list[dict]
    failed: int
    skipped: int
    baked: int
    report_path: Path


# --------------------------------------------------------------------------- one bake

def bake_to_dest(source, preset, formats=("glb",), profile: str = "khronos", seed: int = 1,
                 dest=None, *, name: str | None = None, log=None, frames: int = 0,
                 progress=None) -> dict:
    """Bake one asset with ``preset`` and export it into ``dest`` (the steps of
    ``crackbake bake``): ``source`` is a :class:`baker.load.LoadedMesh`, a mesh file path,
    or None for the preset's built-in asset.  The work happens in a hidden temporary
    folder beside ``dest``, renamed into place when complete; a previous ``dest`` is first
    renamed aside (hidden) so that ``dest`` is never partial.  Returns a summary dict
    (``name``, ``manifest`` file name, ``assets``, ``frames``, ``crack_events``,
    ``crack_edges``, ``warnings``, ``timings``).  ``frames`` > 0 also writes that many
    time-lapse frames; ``progress`` is handed to :func:`baker.bake.bake`."""
    from .export import export_asset, write_frames
    from .pipeline.bake import bake
    from .pipeline.load import load_mesh
    from .presets import build_asset

    if source is None:
        mesh = build_asset(preset)
    elif isinstance(source, (str, os.PathLike)):
        mesh = load_mesh(source)
    else:
        mesh = source
    name = name or mesh.name
    dest = Path(dest)
    dest.parent.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{name}.", dir=dest.parent))
    try:
        if log:
            log(f"baking {name} with preset {preset.name} (seed {seed})")
        settings = preset.bake_settings()
        res = bake(mesh, work / "maps", passes=preset.passes(), settings=settings, seed=seed,
                   name=name, fixed_selector=preset.fixed_selector(), progress=progress)
        ex = export_asset(res, work, formats=list(formats), profile=profile,
                          colors=preset.colors(), preset=preset.name, seed=seed, name=name,
                          base_color_texture=mesh.base_color_texture if settings.keep_uvs
                          else None)
        written = write_frames(res, work, name, frames) if frames else []
        shutil.rmtree(work / "maps")  # the maps the assets use were copied beside them
        old = None
        if dest.exists():
            old = dest.parent / f".{dest.name}.old.{os.getpid()}.{secrets.token_hex(4)}"
            os.replace(dest, old)
        os.replace(work, dest)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
    return {"name": name, "manifest": ex.manifest.name,
            "assets": {k: Path(v).name for k, v in ex.assets.items()},
            "frames": [p.name for p in written], "crack_events": int(res.sim.n_events),
            "crack_edges": int(res.sim.crack_roots.shape[0]), "warnings": list(res.warnings),
            "timings": {k: round(v, 4) for k, v in res.timings.items()}}


# --------------------------------------------------------------------------- manifest

def _need(ok: bool, file: str, key: str, what: str, got) -> None:
    if not ok:
        raise ManifestError(f"{file}: {key}: expected {what}, got {got!r}")


def _str_list(v) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _read_manifest(path: Path) -> dict:
    from .export import FORMATS

    shown = str(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ManifestError(f"{shown}: does not exist") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ManifestError(f"{shown}: cannot be read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ManifestError(f"{shown}: invalid TOML ({e})") from None
    for k in doc:
        _need(k in _TOP_KEYS, shown, k, "one of the keys " + ", ".join(_TOP_KEYS), k)
    _need(isinstance(doc.get("out", ""), str), shown, "out", "a folder path", doc.get("out"))
    formats = doc.get("formats", ["glb"])
    _need(_str_list(formats) and formats and all(f in FORMATS for f in formats), shown,
          "formats", "a non-empty list of " + ", ".join(FORMATS), formats)
    profile = doc.get("profile")
    if profile is not None:
        from .profiles import get_profile

        _need(isinstance(profile, str), shown, "profile", "a profile name", profile)
        try:
            get_profile(profile)
        except ValueError as e:
            raise ManifestError(f"{shown}: profile: {e}") from None
    _need(_int(doc.get("seed", 1)), shown, "seed", "an integer", doc.get("seed"))
    assets = doc.get("asset", [])
    _need(isinstance(assets, list) and assets and all(isinstance(a, dict) for a in assets),
          shown, "asset", "one or more [[asset]] tables", assets)
    for i, a in enumerate(assets):
        key = f"asset[{i}]"
        for k in a:
            _need(k in _ASSET_KEYS, shown, f"{key}.{k}", "one of the keys " +
                  ", ".join(_ASSET_KEYS), k)
        for k in ("input", "name"):
            _need(isinstance(a.get(k, ""), str), shown, f"{key}.{k}", "a string", a.get(k))
        _need(_str_list(a.get("presets")) and a["presets"], shown, f"{key}.presets",
              "a non-empty list of preset names or .toml paths", a.get("presets"))
        _need(_str_list(a.get("set", [])), shown, f"{key}.set", 'a list of "key=value" strings',
              a.get("set"))
        _need(_int(a.get("seed", 1)), shown, f"{key}.seed", "an integer", a.get("seed"))
    return {"out": doc.get("out"), "formats": list(formats), "profile": profile,
            "seed": int(doc.get("seed", 1)), "assets": assets}


def _safe_component(s: str) -> bool:
    return bool(s) and s not in (".", "..") and not s.startswith(".") and "/" not in s \
        and "\\" not in s and "\0" not in s


# --------------------------------------------------------------------------- jobs

def _hash(doc: dict) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode("utf-8")).hexdigest()


def _one_line(e: BaseException) -> str:
    from .pipeline.load import InputError
    from .presets import PresetError

    text = " ".join(str(e).split())
    if isinstance(e, (InputError, PresetError, ManifestError)) and text:
        return text
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _plan(man: dict, base: Path, out: Path) -> list[dict]:
    """Every (asset × preset) job as a dict; a job that cannot even be set up (bad preset,
    bad name, duplicate destination) carries its ``error``."""
    from . import presets as P
    from .export import tool_version
    from .formats.records import sha256
    from .profiles import get_profile

    version = tool_version()
    profile = man["profile"] or "khronos"
    extra = ([f'bake.normal_convention="{get_profile(man["profile"]).normal_convention}"']
             if man["profile"] else [])
    jobs, seen = [], {}
    for i, a in enumerate(man["assets"]):
        inp = (base / a["input"]) if a.get("input") else None
        in_hash = None
        if inp is None:
            in_hash = "builtin"
        else:
            try:
                in_hash = sha256(inp)
            except OSError:
                in_hash = None  # the job's load_mesh reports the problem in its own words
        seed = int(a.get("seed", man["seed"]))
        for spec in a["presets"]:
            job = {"index": len(jobs), "entry": i, "input": str(inp) if inp else None,
                   "preset_spec": spec, "formats": man["formats"], "profile": profile,
                   "seed": seed, "error": None, "hash": None, "preset": None}
            ref = str(base / spec) if spec.lower().endswith(".toml") else spec
            folder = Path(spec).stem if spec.lower().endswith(".toml") else spec
            try:
                preset = P.apply_overrides(ref, list(a.get("set", [])) + extra)
                folder = preset.name
            except Exception as e:  # noqa: BLE001 — any preset problem fails this job only
                preset, job["error"] = None, _one_line(e)
            if a.get("name"):
                name = a["name"]
            elif inp is not None:
                name = inp.stem
            elif preset is not None:
                name = preset.name.replace(" ", "_") or preset.asset.kind
            else:
                name = folder
            job.update(asset=name, preset_name=folder, preset=preset,
                       dest=str(out / folder / name))
            if job["error"] is None:
                for what, s in (("asset name", name), ("preset name", folder)):
                    if not _safe_component(s):
                        job["error"] = (f"{what} {s!r}: expected a folder name (not empty, no "
                                        "'/' or '\\', not starting with '.')")
                        break
            if job["error"] is None and job["dest"] in seen:
                job["error"] = (f"destination {folder}/{name} is also written by job "
                                f"{seen[job['dest']] + 1}; give the asset a distinct name")
            if job["error"] is None:
                seen[job["dest"]] = job["index"]
                if in_hash is not None:
                    job["hash"] = _hash({"input": in_hash, "preset": P.to_toml(preset),
                                         "formats": man["formats"], "profile": profile,
                                         "seed": seed, "name": name, "tool_version": version})
            jobs.append(job)
    return jobs


def _outputs(dest: Path, manifest_name: str, verify: bool) -> list[dict] | None:
    """The files of the asset manifest (path relative to ``dest``, role, sha256); None
    when ``verify`` and some file is missing or differs."""
    from .formats.records import sha256

    try:
        doc = json.loads((dest / manifest_name).read_text(encoding="utf-8"))
        files = doc["files"]
        out = [{"path": f["path"], "role": f["role"], "sha256": f["sha256"]} for f in files]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if verify:
        for f in out:
            p = dest / f["path"]
            if not p.is_file() or sha256(p) != f["sha256"]:
                return None
    return out


def _complete_job(dest: Path, h: str) -> dict | None:
    """The job file of ``dest`` when it records hash ``h`` and every output is intact."""
    try:
        job = json.loads((dest / JOB_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(job, dict) or job.get("hash") != h or not isinstance(job.get("manifest"),
                                                                              str):
        return None
    outputs = _outputs(dest, job["manifest"], verify=True)
    if outputs is None:
        return None
    return {**job, "outputs": outputs}


def _run_job(job: dict) -> dict:
    """Run one job (in this process or a worker): bake, rename into place, write the job
    file last.  Never raises for a failed bake: returns ``{"error": one line}``."""
    from .formats.atomic import write_text

    t0 = time.perf_counter()
    try:
        dest = Path(job["dest"])
        s = bake_to_dest(job["input"], job["preset"], job["formats"], job["profile"],
                         job["seed"], dest, name=job["asset"])
        if job["hash"] is not None:
            write_text(dest / JOB_FILE, json.dumps(
                {"format": JOB_FORMAT, "hash": job["hash"], "manifest": s["manifest"],
                 "crack_events": s["crack_events"], "crack_edges": s["crack_edges"],
                 "warnings": s["warnings"]}, sort_keys=True, indent=1) + "\n")
        return {**s, "error": None, "seconds": time.perf_counter() - t0}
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


# --------------------------------------------------------------------------- public API

def run_batch(manifest_path, *, jobs: int = 1, quiet: bool = True,
              out: str | None = None) -> BatchReport:
    """Run every (asset × preset) job of a batch manifest (module docstring).

    ``jobs``: worker processes (``ProcessPoolExecutor``, spawn; each creates its own EGL
    context lazily); 1 runs in this process.  ``out`` overrides the manifest's ``out``
    (relative to the current folder; the manifest's is relative to the manifest).
    Raises :class:`ManifestError` for an unreadable or invalid manifest; a failing job is
    recorded in the report, never raised.
    """
    from .export import tool_version
    from .formats.atomic import write_text

    if not _int(jobs) or jobs < 1:
        raise ManifestError(f"jobs: expected an integer ≥ 1, got {jobs!r}")
    mpath = Path(manifest_path)
    man = _read_manifest(mpath)
    base = mpath.resolve().parent
    out_dir = (Path(out) if out is not None else base / (man["out"] or "crackbake-out")).resolve()

    def log(msg: str) -> None:
        if not quiet:
            print(f"crackbake: {msg}", file=sys.stderr, flush=True)

    out_dir.mkdir(parents=True, exist_ok=True)
    lock = _lock(out_dir)
    try:
        plan = _plan(man, base, out_dir)
        _clean(out_dir, {j["preset_name"] for j in plan if _safe_component(j["preset_name"])})
        results: dict[int, dict] = {}
        todo = []
        for j in plan:
            t0 = time.perf_counter()
            if j["error"] is not None:
                results[j["index"]] = {"status": "failed", "error": j["error"], "seconds": 0.0}
                continue
            done = _complete_job(Path(j["dest"]), j["hash"]) if j["hash"] else None
            if done is not None:
                results[j["index"]] = {"status": "skipped", "error": None, **done,
                                       "seconds": time.perf_counter() - t0}
            else:
                todo.append(j)
        n = len(plan)

        def finish(j: dict, r: dict) -> None:
            if r["error"] is None:
                r["status"] = "baked"
                r["outputs"] = _outputs(Path(j["dest"]), r["manifest"], verify=False)
            else:
                r["status"] = "failed"
            results[j["index"]] = r
            log(f"[{len(results)}/{n}] {r['status']} {j['preset_name']}/{j['asset']}"
                + (f": {r['error']}" if r["error"] else f" in {r['seconds']:.1f} s"))

        log(f"{n} jobs: {sum(r['status'] == 'skipped' for r in results.values())} up to date, "
            f"{len(todo)} to bake into {out_dir}")
        if jobs == 1 or len(todo) <= 1:
            for j in todo:
                finish(j, _run_job(j))
        elif todo:
            import multiprocessing
            from concurrent.futures import ProcessPoolExecutor, as_completed

            with ProcessPoolExecutor(max_workers=min(jobs, len(todo)),
                                     mp_context=multiprocessing.get_context("spawn")) as pool:
                futures = {pool.submit(_run_job, j): j for j in todo}
                for fut in as_completed(futures):
                    j = futures[fut]
                    try:
                        r = fut.result()
                    except Exception as e:  # noqa: BLE001 — a worker died (BrokenProcessPool)
                        r = {"error": f"worker process failed: {_one_line(e)}", "seconds": 0.0}
                    finish(j, r)

        entries = []
        for j in plan:
            r = results[j["index"]]
            entries.append({
                "asset": j["asset"], "preset": j["preset_name"], "input": j["input"],
                "status": r["status"], "error": r["error"],
                "dest": Path(j["dest"]).relative_to(out_dir).as_posix(),
                "seconds": round(float(r.get("seconds", 0.0)), 3), "hash": j["hash"],
                "seed": j["seed"], "crack_events": r.get("crack_events"),
                "crack_edges": r.get("crack_edges"), "manifest": r.get("manifest"),
                "outputs": r.get("outputs") or []})
        counts = {s: sum(e["status"] == s for e in entries) for s in ("baked", "skipped",
                                                                      "failed")}
        report = out_dir / REPORT_NAME
        write_text(report, json.dumps(
            {"format": REPORT_FORMAT, "manifest": str(mpath.resolve()), "out": str(out_dir),
             "tool_version": tool_version(), "jobs": entries, **counts},
            sort_keys=True, indent=1) + "\n")
        log(f"{counts['baked']} baked, {counts['skipped']} skipped, {counts['failed']} failed; "
            f"report {report}")
        return BatchReport(entries, counts["failed"], counts["skipped"], counts["baked"], report)
    finally:
        if lock is not None:
            lock.close()
