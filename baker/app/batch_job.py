"""One batch job as it runs on a worker — this process, a local process or a Dask worker
on another machine (:mod:`.batch_exec`): rebuild the input from its bytes, bake, write
the asset, and return its files by content with the report's preview, thumbnails and
statistics.

:func:`run_job` never raises for a failed bake: it returns ``{"error": one line}``.  It
writes nothing the client sees unless ``spec.shared_fs`` (workers and client share the
output tree): then it writes the asset folder into place itself (temp-then-rename,
:func:`baker.app.api.write_asset`) and returns only the hashes.  Otherwise it writes into
a private temporary folder, reads the files back (bytes and SHA-256) and removes it; the
client writes them (:mod:`.batch`).  The client writes the job file either way.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import socket
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from baker.pipeline.scratch import make_scratch

from .batch_inputs import InputBundle
from .preset_schema import Preset

#: Edge of the report's thumbnails and of each preview view, pixels.
THUMB = 128
PREVIEW = 192


@dataclass(frozen=True)
class JobSpec:
    """What travels to a worker: everything the bake depends on, by value.

    ``bundle``: the input by content, or None for the preset's built-in asset;
    ``input_path``: the client's path of the input (error messages name it; the worker
    loads it by path only when ``bundle`` is None and it is set — the client could not
    read it, so the loader says why); ``dest``: the client's destination (used only with
    ``shared_fs``); ``report``: render the preview and thumbnails.
    """

    index: int
    asset: str
    preset: Preset
    formats: tuple[str, ...]
    profile: str
    seed: int
    bundle: InputBundle | None
    input_path: str | None
    dest: str
    shared_fs: bool = False
    report: bool = True
    preset_files: tuple[tuple[int, str, bytes], ...] = ()
    tile: bool = False


def preset_files(preset: Preset) -> tuple[tuple[int, str, bytes], ...]:
    """The images the preset's ``image`` stress fields read, by content: (field index,
    file name, bytes), resolved as :meth:`FieldSpec.build` resolves them; an image the
    client cannot read is left out (the worker then reports it in the field's words)."""
    base = Path(preset.source).parent if preset.source else None
    out = []
    for i, f in enumerate(preset.fields):
        if f.type != "image":
            continue
        p = Path(dict(f.params)["image"])
        if base is not None and not p.is_absolute():
            p = base / p
        try:
            out.append((i, p.name, p.read_bytes()))
        except OSError:
            continue
    return tuple(out)


def _preset_here(spec: JobSpec, folder: Path) -> Preset:
    """The spec's preset with its shipped images written under ``folder`` and the fields
    pointing at them (absolute paths, so the preset's own folder no longer matters)."""
    if not spec.preset_files:
        return spec.preset
    import dataclasses

    fields = list(spec.preset.fields)
    for i, name, data in spec.preset_files:
        p = folder / f"field{i}" / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
        fields[i] = dataclasses.replace(fields[i], params=tuple(
            (k, str(p) if k == "image" else v) for k, v in fields[i].params))
    return dataclasses.replace(spec.preset, fields=tuple(fields))


def where() -> dict:
    """Where this runs: the Dask worker's address (``"local"`` outside a worker), host
    name and process id."""
    address = "local"
    try:
        from distributed import get_worker

        address = get_worker().address
    except (ImportError, ValueError):
        pass
    return {"worker": address, "host": socket.gethostname(), "pid": os.getpid()}


def _one_line(e: BaseException) -> str:
    from .batch import _one_line as one

    return one(e)


def files_of(folder: Path) -> list[tuple[str, bytes, str]]:
    """Every file under ``folder``: (POSIX path relative to it, bytes, SHA-256), sorted."""
    out = []
    for p in sorted(folder.rglob("*")):
        if p.is_file():
            data = p.read_bytes()
            out.append((p.relative_to(folder).as_posix(), data, hashlib.sha256(data).hexdigest()))
    return out


def crack_stats(result) -> dict:
    """The report's crack statistics of a bake: events, crack length (mesh units, sum of
    the crack edges), cells (crack-bounded regions, :func:`sim.post.cells`), junctions
    and the share of T-like ones (:func:`sim.network.t_junction_share`, branch directions
    taken two of S's mean edges out, about S's vertex normals)."""
    from sim import network as nw
    from sim import post

    from sim.periodic import min_image

    res = result.sim
    period = getattr(res, "period", None)   # a tile: minimum-image differences
    roots = np.asarray(res.crack_roots, np.int64).reshape(-1, 2)
    pts, edges = nw.crack_graph(res)
    _, lengths = nw.segments(pts, edges, period)
    _, n_cells = post.cells(res, return_count=True)
    share, n_junctions = None, 0
    if edges.shape[0]:
        P, F = np.asarray(res.positions, np.float64), np.asarray(res.faces, np.int64)
        e = min_image(P[F[:, [1, 2, 0]]] - P[F], period)       # (M, 3, 3) edge vectors
        fn = np.cross(e[:, 0], -e[:, 2])
        vn = np.zeros_like(P)
        for k in range(3):
            np.add.at(vn, F[:, k], fn)
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-300)
        h = float(np.linalg.norm(e, axis=2).mean())
        angles = nw.junction_angles(pts, edges, 2.0 * h, normals=vn[np.unique(roots)],
                                    period=period)
        n_junctions = int(angles.shape[0])
        if n_junctions:
            share = round(nw.t_junction_share(angles), 4)
    return {"events": int(res.n_events), "crack_edges": int(edges.shape[0]),
            "crack_length": round(float(lengths.sum()), 6), "cells": int(n_cells),
            "junctions": n_junctions, "t_junction_share": share}


def _fit(px: np.ndarray, edge: int) -> np.ndarray:
    """(H, W, C) floats box-averaged down to at most ``edge`` texels across."""
    k = max(1, int(np.ceil(max(px.shape[:2]) / edge)))
    H, W = (px.shape[0] // k) * k, (px.shape[1] // k) * k
    return px[:H, :W].reshape(H // k, k, W // k, k, -1).mean(axis=(1, 3))


def _png(px: np.ndarray, colorspace: str, tmp: Path) -> bytes:
    from baker.formats.images import write_png8

    path = tmp / "thumb.png"
    write_png8(path, np.clip(px, 0.0, 1.0).astype(np.float32), colorspace)
    return path.read_bytes()


def report_images(baked, pkg, asset_file: Path | None, tmp: Path) -> dict[str, bytes]:
    """PNG bytes of the report's images: ``preview`` (lit, from the written asset, two
    views) and the ``mask``, ``normal``, ``height`` and ``base_color`` thumbnails."""
    m = pkg.maps
    height = np.asarray(m.height.pixels if m.height is not None
                        else baked.result.maps["height"].texels, np.float64)[..., :1]
    lo, hi = float(height.min()), float(height.max())
    height = (height - lo) / (hi - lo) if hi > lo else np.zeros_like(height)
    mask = np.asarray(baked.result.maps["crack_mask"].texels, np.float64)[..., :1]
    out = {"mask": _png(_fit(mask, THUMB), "linear", tmp),
           "normal": _png(_fit(np.asarray(m.normal.pixels, np.float64)[..., :3], THUMB),
                          "linear", tmp),
           "height": _png(_fit(height, THUMB), "linear", tmp),
           "base_color": _png(_fit(np.asarray(m.base_color.pixels, np.float64), THUMB),
                              "sRGB", tmp)}
    if asset_file is not None:
        from .preview import render_preview

        render_preview(asset_file, tmp / "preview.png", size=PREVIEW, views=2)
        out["preview"] = (tmp / "preview.png").read_bytes()
    return out


def _record(baked, written, stats: dict) -> dict:
    from .api import input_record

    return {"manifest": written.manifest.name, "crack_events": stats["events"],
            "crack_edges": stats["crack_edges"], "stats": stats,
            **input_record(baked.result)}     # repairs, warnings, meters_per_unit


def run_job(spec: JobSpec) -> dict:
    """Run one job (module notes).  Returns ``record`` (deterministic: manifest name,
    crack statistics, warnings, repairs), ``files`` ([(path, bytes, sha256)], empty with
    ``shared_fs``), ``images`` (report PNGs), ``timings`` (stage → s), ``seconds``,
    ``where`` and ``error`` (None, or one line naming the client's input path)."""
    from .api import bake_asset, package_asset, write_asset

    t0 = time.perf_counter()
    started = time.time()
    tmp = make_scratch("crackbake-job-")   # swept by the next job if this worker is killed
    try:
        source = spec.input_path
        if spec.bundle is not None:
            source = spec.bundle.materialize(tmp / "input")
        preset = _preset_here(spec, tmp / "preset")
        baked = bake_asset(source, preset, seed=spec.seed, name=spec.asset, tile=spec.tile)
        t = time.perf_counter()
        dest = Path(spec.dest) if spec.shared_fs else tmp / "out" / spec.asset
        written = write_asset(baked, dest, formats=spec.formats, profile=spec.profile)
        timings = {k: round(v, 4) for k, v in baked.result.timings.items()}
        timings["write"] = round(time.perf_counter() - t, 4)
        t = time.perf_counter()
        stats = crack_stats(baked.result)
        images = {}
        if spec.report:
            pkg = written.package if written.package is not None else package_asset(baked)
            main = next(iter(written.assets.values()), None)
            (tmp / "img").mkdir()
            images = report_images(baked, pkg, main, tmp / "img")
        timings["report"] = round(time.perf_counter() - t, 4)
        files = [] if spec.shared_fs else files_of(dest)
        return {"record": _record(baked, written, stats), "files": files, "images": images,
                "timings": timings, "error": None, "started": started,
                "seconds": time.perf_counter() - t0, "where": where()}
    except Exception as e:  # noqa: BLE001 — every job is independent
        msg = _one_line(e)
        if spec.bundle is not None and spec.input_path:   # name the client's file
            msg = msg.replace(str(tmp / "input" / spec.bundle.root), spec.input_path)
        return {"error": msg, "started": started, "seconds": time.perf_counter() - t0,
                "where": where()}
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
