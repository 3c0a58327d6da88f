"""Batches on a real Dask cluster: a ``dask scheduler`` and ``dask worker`` processes on
127.0.0.1 (bounded waits, always stopped), the same bytes as a local run, a worker killed
mid-job (the job re-runs elsewhere; twice → failed, then resumed), Ctrl-C, and inputs
that travel by content."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import pytest
from test_batch import hidden_dirs, intact, snapshot

from baker.app.batch import REPORT_NAME, plan, run_batch
from baker.app.batch_inputs import input_bundle
from baker.app.batch_job import run_job
from baker.app.batch_manifest import read_manifest

pytestmark = pytest.mark.usefixtures("gl")

TINY = '["bake.resolution=64", "bake.sim_triangles=1500", "bake.supersample=1"]'
#: A job slow enough (a few seconds) to be killed in the middle.
SLOWER = '["bake.resolution=128", "bake.sim_triangles=6000", "bake.supersample=1"]'
WAIT = 120          # seconds: the longest any start-up or batch may take here
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1",
       "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1"}
DASK = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
WORKER = [sys.executable, "-m", "distributed.cli.dask_worker"]


def wait_for(cond, what: str, timeout: float = WAIT, every: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        time.sleep(every)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)


class Cluster:
    """A scheduler and the workers started on it (by name)."""

    def __init__(self, tmp: Path):
        from distributed import Client

        self.tmp = tmp
        self.workers: dict[str, subprocess.Popen] = {}
        info = tmp / "scheduler.json"
        self.scheduler = subprocess.Popen(
            DASK + ["--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(info)], env=ENV, cwd=tmp,
            stdout=subprocess.DEVNULL, stderr=open(tmp / "scheduler.log", "w"))
        wait_for(lambda: info.is_file() and info.stat().st_size > 0, "the scheduler file")
        self.address = json.loads(info.read_text())["address"]
        self.client = Client(self.address, timeout=WAIT)

    def start(self, name: str) -> None:
        self.workers[name] = subprocess.Popen(
            WORKER + [self.address, "--nthreads", "1", "--no-nanny", "--name", name,
                      "--no-dashboard", "--death-timeout", "60"], env=ENV, cwd=self.tmp,
            stdout=subprocess.DEVNULL, stderr=open(self.tmp / f"{name}.log", "w"))
        wait_for(lambda: name in self.names(), f"worker {name} to join")

    def names(self) -> dict[str, str]:
        """worker name → address."""
        return {w["name"]: a for a, w in self.client.scheduler_info()["workers"].items()}

    def kill(self, name: str) -> None:
        self.workers[name].send_signal(signal.SIGKILL)
        self.workers[name].wait(timeout=30)
        wait_for(lambda: name not in self.names(), f"the scheduler to drop {name}")

    def stop_workers(self) -> None:
        for p in self.workers.values():
            stop(p)
        self.workers.clear()
        wait_for(lambda: not self.names(), "the workers to leave")

    def close(self) -> None:
        for p in self.workers.values():
            stop(p)
        try:
            self.client.close(timeout=10)
        finally:
            stop(self.scheduler)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    c = Cluster(tmp_path_factory.mktemp("dask"))
    try:
        yield c
    finally:
        c.close()


@pytest.fixture
def workers(cluster):
    yield cluster
    cluster.stop_workers()


def write_inputs(d: Path) -> None:
    """A plane OBJ in a subfolder whose MTL and base-colour texture lie elsewhere
    (``../materials``): the bundle must carry all three."""
    from baker.formats.images import write_png8
    from sim import primitives

    (d / "meshes").mkdir()
    (d / "materials").mkdir()
    pos, faces = primitives.plane(12, 1.0, 0.2, rng=0)
    uv = pos[:, :2] + 0.5
    lines = ["mtllib ../materials/plane.mtl", "usemtl clay"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pos]
    lines += [f"vt {u:.6f} {v:.6f}" for u, v in uv]
    lines += [f"f {a + 1}/{a + 1} {b + 1}/{b + 1} {c + 1}/{c + 1}" for a, b, c in faces]
    (d / "meshes" / "plane.obj").write_text("\n".join(lines) + "\n")
    (d / "materials" / "plane.mtl").write_text("newmtl clay\nKd 1 1 1\nmap_Kd clay.png\n")
    yy, xx = __import__("numpy").mgrid[0:32, 0:32] / 31.0
    write_png8(d / "materials" / "clay.png",
               __import__("numpy").stack([xx, yy, 0.5 + 0 * xx], -1), "sRGB")


def manifest(out: str, slow: bool = False, keep: bool = True) -> str:
    s = SLOWER if slow else TINY
    keep_uvs = s.replace('"]', '", "bake.keep_uvs=true"]') if keep else s
    return (f'out = "{out}"\nseed = 2\n[[asset]]\npresets = ["mud", "wood-grain"]\nset = {s}\n'
            f'[[asset]]\ninput = "meshes/plane.obj"\nname = "clay"\npresets = ["mud"]\n'
            f'set = {keep_uvs}\n')


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The reference: the manifests run in this process."""
    d = tmp_path_factory.mktemp("dask-local")
    write_inputs(d)
    (d / "fast.toml").write_text(manifest("fast"))
    (d / "slow.toml").write_text(manifest("slow", slow=True))
    fast, slow = run_batch(d / "fast.toml"), run_batch(d / "slow.toml")
    assert fast.baked == slow.baked == 3
    return d, snapshot(d / "fast"), snapshot(d / "slow")


def test_input_travels_by_content(local, tmp_path):
    d, _, _ = local
    b = input_bundle(d / "meshes" / "plane.obj")
    assert sorted(b.files) == ["d0/plane.obj", "materials/clay.png", "materials/plane.mtl"]
    assert b.root == "d0/plane.obj"
    job = next(j for j in plan(read_manifest(d / "fast.toml"), tmp_path) if j.asset == "clay")
    from baker.app.batch import _spec

    spec = _spec(job, {}, shared_fs=False, report=False)
    moved = replace(spec, input_path=str(tmp_path / "nowhere" / "plane.obj"))   # no path
    r = run_job(moved)
    assert r["error"] is None
    ref = {f["path"]: f["sha256"] for f in json.loads(
        (d / "fast" / "mud" / "clay" / "clay_manifest.json").read_text())["files"]}
    assert {p: h for p, _, h in r["files"] if p in ref} == ref
    # the texture came along: change it and the job's hash (and base colour) change
    from baker.formats.images import write_png8

    write_png8(tmp_path / "x.png", __import__("numpy").zeros((4, 4, 3)), "sRGB")
    files = dict(b.files, **{"materials/clay.png": (tmp_path / "x.png").read_bytes()})
    assert replace(b, files=files).digest() != b.digest()


def test_scheduler_run_gives_the_local_bytes(local, workers, tmp_path):
    d, fast, _ = local
    workers.start("w0")
    workers.start("w1")
    rep = run_batch(d / "fast.toml", scheduler=workers.address, out=str(tmp_path / "out"))
    assert (rep.baked, rep.failed) == (3, 0)
    assert snapshot(tmp_path / "out") == fast
    addresses = set(workers.names().values())
    for e in rep.entries:
        assert e["where"]["worker"] in addresses and e["where"]["host"] == socket.gethostname()
        assert e["seconds"] > 0 and e["timings"]["simulate"] > 0
    doc = json.loads((tmp_path / "out" / REPORT_NAME).read_text())
    assert doc["where"] == "dask"
    # a re-run through the cluster skips everything
    assert run_batch(d / "fast.toml", scheduler=workers.address,
                     out=str(tmp_path / "out")).skipped == 3


def test_shared_fs_workers_write_in_place(local, workers, tmp_path):
    d, fast, _ = local
    workers.start("w0")
    rep = run_batch(d / "fast.toml", scheduler=workers.address, out=str(tmp_path / "out"),
                    shared_fs=True)
    assert rep.baked == 3 and snapshot(tmp_path / "out") == fast


def _processing(cluster, name: str) -> list[str]:
    addr = cluster.names().get(name)
    return list(cluster.client.processing().get(addr, [])) if addr else []


def _busy(cluster) -> tuple[str, list[str]] | None:
    """(name, task keys) of a worker that is running a job, else None."""
    for name in list(cluster.workers):
        keys = _processing(cluster, name)
        if keys:
            return name, keys
    return None


def test_worker_killed_mid_job_loses_nothing(local, workers, tmp_path):
    d, _, slow = local
    workers.start("w0")
    workers.start("w1")
    out = tmp_path / "out"
    box = {}
    t = threading.Thread(target=lambda: box.update(rep=run_batch(
        d / "slow.toml", scheduler=workers.address, out=str(out))), daemon=True)
    t.start()
    victim, keys = wait_for(lambda: _busy(workers), "a job on a worker", every=0.02)
    time.sleep(0.5)                                    # in the middle of it
    workers.kill(victim)
    t.join(timeout=WAIT * 2)
    assert not t.is_alive(), "the batch did not finish after the kill"
    rep = box["rep"]
    assert (rep.baked, rep.failed) == (3, 0)
    index = int(str(keys[0]).split("-")[2])
    (survivor,) = workers.names().values()
    assert rep.entries[index]["where"]["worker"] == survivor   # re-ran on the other worker
    assert snapshot(out) == slow and not hidden_dirs(out)
    for e in rep.entries:
        assert intact(out / e["dest"])


def test_job_whose_workers_die_twice_fails_then_resumes(local, workers, tmp_path):
    d, _, slow = local
    (d / "one.toml").write_text(f'out = "one"\nseed = 2\n[[asset]]\npresets = ["mud"]\n'
                                f'set = {SLOWER}\n')
    workers.start("w0")
    workers.start("w1")
    out = tmp_path / "out"
    box = {}
    t = threading.Thread(target=lambda: box.update(rep=run_batch(
        d / "one.toml", scheduler=workers.address, out=str(out))), daemon=True)
    t.start()
    for _ in range(2):          # wherever the job runs, its worker dies — twice
        victim, _keys = wait_for(lambda: _busy(workers), "the job on a worker", every=0.02)
        time.sleep(0.3)
        workers.kill(victim)
        workers.workers.pop(victim)
    t.join(timeout=WAIT)
    assert not t.is_alive()
    rep = box["rep"]
    assert rep.failed == 1 and "KilledWorker" in rep.entries[0]["error"]
    assert not (out / "mud" / "mud").exists() and not hidden_dirs(out)
    workers.start("w2")
    rep = run_batch(d / "one.toml", scheduler=workers.address, out=str(out))
    assert rep.baked == 1 and snapshot(out / "mud") == {
        k[len("mud/"):]: v for k, v in slow.items() if k.startswith("mud/mud/")}


def test_ctrl_c_cancels_and_the_next_run_resumes(local, workers, tmp_path):
    # the slow manifest: with the tiny one a loaded machine finished the batch before
    # the signal landed (exit 0, not 130)
    d, _, slow = local
    workers.start("w0")
    out = tmp_path / "out"
    env = {**ENV, "PYTHONPATH": str(Path(__file__).resolve().parents[3])}
    proc = subprocess.Popen([sys.executable, "-m", "baker.app.cli", "batch", str(d / "slow.toml"),
                             "--scheduler", workers.address, "--out", str(out), "--quiet"],
                            env=env, stderr=subprocess.PIPE)
    try:
        wait_for(lambda: _processing(workers, "w0"), "a job on w0", every=0.02)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=60) == 130
    finally:
        stop(proc)
    wait_for(lambda: not workers.client.processing().get(workers.names()["w0"]),
             "the cancelled job to leave the worker")
    doc = json.loads((out / REPORT_NAME).read_text())
    assert "cancelled" in {e["status"] for e in doc["jobs"]} and not hidden_dirs(out)
    rep = run_batch(d / "slow.toml", scheduler=workers.address, out=str(out))
    assert rep.failed == 0 and rep.baked + rep.skipped == 3 and snapshot(out) == slow


def test_preset_images_travel_by_content(tmp_path):
    """A preset .toml of one's own whose image fields name PNGs beside it: the job carries
    the images, so it bakes the same bytes after the preset's folder is gone."""
    from baker.app.batch import _spec

    mine = tmp_path / "mine"
    mine.mkdir()
    presets = Path(__file__).resolve().parents[3] / "presets"
    for f in ("image-stress.toml", "image-stress.png", "image-stress-region.png"):
        (mine / f).write_bytes((presets / f).read_bytes())
    (tmp_path / "b.toml").write_text('out = "out"\n[[asset]]\n'
                                     f'presets = ["mine/image-stress.toml"]\nset = {TINY}\n')
    assert run_batch(tmp_path / "b.toml").baked == 1
    (job,) = plan(read_manifest(tmp_path / "b.toml"), tmp_path / "out")
    spec = _spec(job, {}, shared_fs=False, report=False)
    assert [name for _, name, _ in spec.preset_files] == ["image-stress.png",
                                                        "image-stress-region.png"]
    (mine).rename(tmp_path / "gone")
    r = run_job(spec)
    assert r["error"] is None
    ref = snapshot(tmp_path / "out" / "image-stress" / "image-stress")
    ref.pop(".crackbake-job.json")                       # the client writes that one
    assert {p: h for p, _, h in r["files"] if p in ref} == ref and len(ref) > 5
    # without the images the same job fails, naming the missing file
    r = run_job(replace(spec, preset_files=()))
    assert r["error"] is not None and "image-stress.png" in r["error"]
