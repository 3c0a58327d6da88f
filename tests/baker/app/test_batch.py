"""Batch bakes (baker.app.batch): failures isolated, resumable re-runs, SIGKILL recovery,
parallel workers giving the same bytes as one process."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO, assert_colour_tags

from baker.app.batch import JOB_FILE, REPORT_FILES, ManifestError, run_batch
from baker.formats.records import sha256

pytestmark = pytest.mark.usefixtures("gl")  # every test bakes through a real EGL context

TINY = '["bake.resolution=64", "bake.sim_triangles=1500", "bake.supersample=1"]'
PRESETS = '["mud", "wood-grain"]'


def write_inputs(d: Path) -> None:
    from sim import primitives

    pos, faces = primitives.plane(16, 1.0, 0.2, rng=0)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pos]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    (d / "plane.obj").write_text("\n".join(lines) + "\n")
    (d / "corrupt.obj").write_bytes(b"\x00\xff\x89PNG\r\n garbage \x01\x02" * 64)


def manifest_text(out: str, tile_set: str = TINY, corrupt: bool = True) -> str:
    text = f'out = "{out}"\nformats = ["glb"]\nseed = 3\n\n'
    text += f"[[asset]]\npresets = {PRESETS}\nset = {TINY}\n\n"
    text += f'[[asset]]\ninput = "plane.obj"\nname = "tile"\npresets = {PRESETS}\nset = {tile_set}\n\n'
    if corrupt:
        text += f'[[asset]]\ninput = "corrupt.obj"\npresets = {PRESETS}\nset = {TINY}\n'
    return text


def intact(dest: Path) -> bool:
    """Every file the asset manifest of ``dest`` lists exists with its SHA-256."""
    (man,) = dest.glob("*_manifest.json")
    files = json.loads(man.read_text())["files"]
    return bool(files) and all((dest / f["path"]).is_file()
                               and sha256(dest / f["path"]) == f["sha256"] for f in files)


def snapshot(out: Path) -> dict[str, str]:
    return {p.relative_to(out).as_posix(): sha256(p) for p in sorted(out.rglob("*"))
            if p.is_file() and p.name not in ("batch_report.json", "batch_report.html",
                                                   ".crackbake-batch.lock")}


def hidden_dirs(out: Path) -> list[Path]:
    return [p for p in out.rglob(".*") if p.is_dir()]


@pytest.fixture(scope="module")
def first(tmp_path_factory):
    d = tmp_path_factory.mktemp("batch")
    write_inputs(d)
    (d / "batch.toml").write_text(manifest_text("out"))
    t0 = time.perf_counter()
    rep = run_batch(d / "batch.toml", jobs=1)
    return d, rep, snapshot(d / "out"), time.perf_counter() - t0


def test_failures_isolated_and_outputs_complete(first):
    d, rep, _, _ = first
    assert (rep.baked, rep.skipped, rep.failed) == (4, 0, 2)
    assert [(e["asset"], e["preset"], e["status"]) for e in rep.entries] == [
        ("mud", "mud", "baked"), ("wood-grain", "wood-grain", "baked"),
        ("tile", "mud", "baked"), ("tile", "wood-grain", "baked"),
        ("corrupt", "mud", "failed"), ("corrupt", "wood-grain", "failed")]
    out = d / "out"
    for e in rep.entries:
        if e["status"] == "failed":
            assert "corrupt.obj" in e["error"] and "\n" not in e["error"]
            assert not (out / e["dest"]).exists()
            continue
        dest = out / e["dest"]
        assert dest == out / e["preset"] / e["asset"] and intact(dest)
        assert assert_colour_tags(dest) == 9 + 4      # the files, the glb's four slots
        assert e["error"] is None and e["crack_events"] > 0 and e["crack_edges"] > 0
        assert (dest / f"{e['asset']}.glb").is_file()
        assert {o["path"] for o in e["outputs"]} >= {f"{e['asset']}.glb",
                                                      f"{e['asset']}_cracks.json"}
        assert all(sha256(dest / o["path"]) == o["sha256"] for o in e["outputs"])
        assert json.loads((dest / JOB_FILE).read_text())["hash"] == e["hash"]
    report = json.loads(rep.report_path.read_text())
    assert rep.report_path == out / "batch_report.json"
    assert report["jobs"] == rep.entries and report["failed"] == 2
    assert not hidden_dirs(out)


def test_rerun_skips_and_changed_override_rebakes_only_that_entry(first, tmp_path):
    d, rep1, snap, _ = first
    rep2 = run_batch(d / "batch.toml")
    assert (rep2.baked, rep2.skipped, rep2.failed) == (0, 4, 2)
    assert [e["hash"] for e in rep2.entries] == [e["hash"] for e in rep1.entries]
    assert [e["outputs"] for e in rep2.entries] == [e["outputs"] for e in rep1.entries]
    assert [e["crack_events"] for e in rep2.entries] == [e["crack_events"] for e in rep1.entries]
    assert sum("corrupt.obj" in (e["error"] or "") for e in rep2.entries) == 2

    changed = TINY.replace("resolution=64", "resolution=32")
    (d / "changed.toml").write_text(manifest_text("out", tile_set=changed))
    rep3 = run_batch(d / "changed.toml")
    assert [e["status"] for e in rep3.entries] == ["skipped", "skipped", "baked", "baked",
                                                   "failed", "failed"]
    for e in rep3.entries[2:4]:
        assert intact(d / "out" / e["dest"])
    # the untouched jobs' files are byte-identical; a damaged output is re-baked
    snap3 = snapshot(d / "out")
    assert {k: v for k, v in snap3.items() if "/tile/" not in k} == \
        {k: v for k, v in snap.items() if "/tile/" not in k}
    victim = d / "out" / "mud" / "mud" / "mud_Normal.png"
    victim.write_bytes(b"damaged")
    rep4 = run_batch(d / "changed.toml")
    assert [e["status"] for e in rep4.entries[:4]] == ["baked", "skipped", "skipped", "skipped"]
    assert sha256(victim) == snap["mud/mud/mud_Normal.png"]


def test_parallel_jobs_give_the_same_bytes(first, tmp_path):
    d, rep1, snap, _ = first
    rep = run_batch(d / "batch.toml", jobs=2, out=str(tmp_path / "par"))
    assert (rep.baked, rep.skipped, rep.failed) == (4, 0, 2)
    assert [(e["asset"], e["preset"], e["status"], e["hash"]) for e in rep.entries] == \
        [(e["asset"], e["preset"], e["status"], e["hash"]) for e in rep1.entries]
    assert snapshot(tmp_path / "par") == snap


def test_sigkill_mid_run_then_rerun_completes(first):
    d, _, snap, _ = first
    (d / "killed.toml").write_text(manifest_text("killed", corrupt=False))
    out = d / "killed"
    code = f"from baker.app.batch import run_batch; run_batch({str(d / 'killed.toml')!r})"
    env = {**os.environ, "PYTHONPATH": str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO, env=env)
    try:
        deadline = time.monotonic() + 240     # generous: the machine may be shared
        seen = False
        while time.monotonic() < deadline and proc.poll() is None:
            if list(out.glob(f"*/*/{JOB_FILE}")):
                seen = True
                break
            time.sleep(0.01)
        assert proc.poll() is None, "the batch finished before it could be killed"
        assert seen, "no job finished within the deadline"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    # what a kill leaves: complete destinations, hidden temp folders, nothing partial
    for dest in out.glob("*/[!.]*"):
        if dest.parent.name != REPORT_FILES:
            assert intact(dest), dest
    print("left by the kill:", [p.name for p in hidden_dirs(out)])
    rep = run_batch(d / "killed.toml")
    assert rep.failed == 0 and rep.baked + rep.skipped == 4
    assert rep.skipped >= 1 and rep.baked >= 1
    assert not hidden_dirs(out)
    for e in rep.entries:
        assert intact(out / e["dest"])
    assert snapshot(out) == snap  # the corrupt entry never wrote anything


def test_a_job_failing_in_its_exporter_keeps_the_previous_output(tmp_path, monkeypatch):
    """A job that fails late — its glb writer raises after the job's temporary folder
    holds the new textures — is reported with its one-line error, leaves no hidden folder
    and the earlier good output of the same asset byte for byte; the next run re-bakes it."""
    from baker.formats import write as write_mod

    man = tmp_path / "batch.toml"

    def manifest(resolution: int) -> str:
        tiny = TINY.replace("resolution=64", f"resolution={resolution}")
        return f'out = "out"\nformats = ["glb"]\n[[asset]]\npresets = ["mud"]\nset = {tiny}\n'

    man.write_text(manifest(64))
    assert run_batch(man).baked == 1
    dest = tmp_path / "out" / "mud" / "mud"
    before = snapshot(dest.parent)
    real = write_mod.WRITERS[".glb"]

    def broken(pkg, path):
        assert path.parent.name.startswith(".mud."), "not writing into the temporary folder"
        assert (path.parent / "mud_Normal.png").is_file()
        raise OSError("disk full (simulated)")

    monkeypatch.setitem(write_mod.WRITERS, ".glb", broken)
    man.write_text(manifest(32))                 # a new hash: the job re-bakes
    rep = run_batch(man)
    assert (rep.baked, rep.failed) == (0, 1)
    assert rep.entries[0]["error"] == "OSError: disk full (simulated)"
    assert snapshot(dest.parent) == before
    assert not hidden_dirs(tmp_path / "out")
    monkeypatch.setitem(write_mod.WRITERS, ".glb", real)
    rep = run_batch(man)
    assert rep.baked == 1 and intact(dest) and snapshot(dest.parent) != before


def test_manifest_errors_name_the_file_and_key(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text('formats = ["fbx"]\n[[asset]]\npresets = ["mud"]\n')
    with pytest.raises(ManifestError, match=r"m\.toml: formats: expected"):
        run_batch(m)
    m.write_text('[[asset]]\npresets = ["mud"]\nsets = []\n')
    with pytest.raises(ManifestError, match=r"asset\[0\]\.sets"):
        run_batch(m)
    m.write_text('[[asset]]\npresets = ["no-such-preset"]\n')
    rep = run_batch(m, out=str(tmp_path / "o"))
    assert rep.failed == 1 and "no-such-preset" in rep.entries[0]["error"]
