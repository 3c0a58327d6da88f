"""Texture atlas (UV unwrap) of the output mesh with xatlas, run in a child process.

xatlas has been seen to crash (segfault) on a perfectly symmetric icosphere and to take
minutes on dense closed meshes, so it never runs in the caller's process: the arrays
go to ``python -m baker.pipeline.xatlas_child IN.npz OUT.npz`` through a temporary folder.  A crash
(killed by a signal, or no result) is retried once with the positions jittered by
:data:`JITTER` × the bounding-box size (seeded, so deterministic); a second crash or a
time-out raises :class:`UnwrapError`.

Conventions
-----------
* ``uv`` follows glTF: (0, 0) is the top-left corner of the texture, u to the right and
  v *downward*, i.e. ``uv * resolution`` are texel coordinates (x = column, y = row,
  texel centres at i + 0.5).  It is xatlas's own texel layout divided by the texture
  size, so padding in texels is exactly what was asked.
* The atlas is square, ``resolution`` × ``resolution`` texels, and holds every chart
  (one atlas page).  xatlas, given only a resolution, estimates a texel density that
  can miss it either way (2251² for a cube at 2048, 300² for fuze.obj at 1024); the
  child searches the density (a few re-packs) for the largest that fits one page, and
  stops once the page is :data:`PACK_FILL` full.
* Charts are separated by at least ``padding_px`` empty texels (xatlas dilates every
  chart's conservative raster by that many texels before packing).
* No two UV triangles overlap: the parent checks (:func:`uv_overlaps`) and, if xatlas
  folded a chart over itself (its default ChartOptions do on Blender's Suzanne), runs
  it again with the next of :data:`CHART_FALLBACKS`.
"""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .meshcheck import checked_mesh
from .scratch import scratch
from .xatlas_child import _EXIT_NO_FIT, _EXIT_REPORTED, NO_CHART

MAX_FACES = 200_000  #: above this, xatlas takes minutes: simplify first
JITTER = 1e-7  #: crash retry: positions moved by ≤ this × bbox size (far below any feature)
JITTER_SEED = 0  #: the jitter is seeded: the retry is deterministic too
AREA_TOL = 1e-12  #: faces with area ≤ this × size² are degenerate: refused
#: xatlas ChartOptions tried in turn until the atlas has no overlapping UV triangles: its
#: defaults first; with them xatlas folds a chart of Blender's Suzanne over itself, and
#: more chart-growing iterations (or a lower merge cost) fix that.
CHART_FALLBACKS = ({}, {"max_iterations": 4}, {"max_iterations": 4, "max_cost": 1.0})
#: xatlas sees the mesh centred at these sizes in turn (its epsilons are absolute, and
#: whether it folds a chart varies with the scale: Suzanne folds at 1 and 2, not at 10)
UNIT_SCALES = (1.0, 10.0, 100.0)
SCALE_RETRY_FACES = 5000  #: larger meshes skip the other scales (minutes) for LONE_ROUNDS
LONE_ROUNDS = 2  #: last resort: faces still overlapping are charted apart, this many times
OVERLAP_EPS = 1e-3  #: UV triangles overlap when they interpenetrate by > this many texels


class UnwrapError(RuntimeError):
    """xatlas crashed twice, timed out, or could not pack the charts into one atlas."""


class _NoFit(UnwrapError):
    """The charts did not fit one atlas at any density tried (retried with less padding)."""


@dataclass(frozen=True, eq=False)
class Atlas:
    """A texture atlas of a triangle mesh.

    Attributes
    ----------
    vmapping : (K,) int64 — the input vertex of each atlas vertex (vertices on chart
        seams are duplicated: K ≥ N).
    faces : (M, 3) int64 — the input faces, same order and winding, indexing atlas
        vertices.
    uv : (K, 2) float64 — texture coordinates in [0, 1], glTF convention ((0, 0) at the
        top-left, v down, ``uv * resolution`` = texel coordinates).
    face_chart : (M,) int64 — chart id of each face, numbered in order of first face.
    charts : int — number of charts.
    utilization : float — fraction of the resolution² texels covered by charts.
    resolution : int — texture size in texels (square).
    padding_px : int — empty texels kept between charts.
    texels_per_unit : float — texel density used (texels per mesh unit).
    jittered : bool — True when the first xatlas run crashed and the result comes from the
        retry on jittered positions (see module docstring).
    chart_options : dict — the xatlas ChartOptions overrides used ({} = its defaults; see
        :data:`CHART_FALLBACKS`).
    overlapping_faces : int — faces whose UV triangle overlaps another's (0 unless every
        fallback overlapped; then the atlas with the fewest is returned).
    proxy_faces : int — faces xatlas left out of every chart (slivers), charted apart.
    """

    vmapping: np.ndarray
    faces: np.ndarray
    uv: np.ndarray
    face_chart: np.ndarray
    charts: int
    utilization: float
    resolution: int
    padding_px: int
    texels_per_unit: float
    jittered: bool
    chart_options: dict
    overlapping_faces: int
    proxy_faces: int = 0


def default_padding(resolution: int) -> int:
    """Default chart padding in texels: ``max(2, resolution // 256)`` (8 at 2048²)."""
    return max(2, int(resolution) // 256)


def unwrap(positions, faces, *, resolution: int = 2048, padding_px: int | None = None,
           timeout_s: float = 60.0, max_faces: int = MAX_FACES) -> Atlas:
    """Cut a mesh into charts and pack them into one square texture atlas (xatlas).

    Parameters
    ----------
    positions : (N, 3) array_like of float — vertex positions (mesh units).
    faces : (M, 3) array_like of int — triangles, non-degenerate.
    resolution : int — texture size in texels (the atlas is resolution × resolution).
    padding_px : int, optional — empty texels between charts; default
        :func:`default_padding` (xatlas's own default, 0, bleeds at lower mip levels).
    timeout_s : float — wall-clock limit for the xatlas child processes, seconds (all
        tries together: crash retry and chart-option fallbacks).
    max_faces : int — refuse larger meshes (``simplify first``).

    Returns
    -------
    Atlas

    Raises
    ------
    ValueError
        Bad shapes or values, degenerate faces, more than ``max_faces`` faces.
    UnwrapError
        xatlas crashed on the input and on the jittered retry, ran past ``timeout_s``
        (the child is killed), or could not pack the charts into one atlas.

    Notes
    -----
    xatlas ChartOptions are its defaults; PackOptions: ``resolution``, ``padding`` as
    given, bilinear expansion and chart rotation on (defaults).  Deterministic: the same
    input gives the same atlas.
    """
    pos, fcs = checked_mesh(positions, faces)
    if pos.shape[0] < 3:
        raise ValueError(f"positions: expected an (N, 3) float array with N ≥ 3, got {pos.shape}")
    if fcs.shape[0] > max_faces:
        raise ValueError(f"faces: {fcs.shape[0]} faces exceed the unwrap limit max_faces="
                         f"{max_faces} (xatlas would take minutes): simplify first "
                         "(baker.pipeline.simplify.simplify)")
    size = _size(pos)
    p = pos[fcs]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    bad = np.nonzero(area <= AREA_TOL * size * size)[0]
    if bad.size:
        raise ValueError(f"faces: expected non-degenerate triangles, {bad.size} have zero "
                         f"area (first: face {bad[0]}); clean the mesh first")
    if isinstance(resolution, bool) or not isinstance(resolution, (int, np.integer)) \
            or not 16 <= resolution <= 32768:
        raise ValueError(f"resolution: expected an int texture size in [16, 32768], "
                         f"got {resolution!r}")
    resolution = int(resolution)
    pad = default_padding(resolution) if padding_px is None else padding_px
    if isinstance(pad, bool) or not isinstance(pad, (int, np.integer)) \
            or not 0 <= pad < resolution // 4:
        raise ValueError(f"padding_px: expected an int in [0, {resolution // 4}), got {pad!r}")
    pad = int(pad)
    if not (timeout_s > 0 and np.isfinite(timeout_s)):
        raise ValueError(f"timeout_s: expected a positive number of seconds, got {timeout_s!r}")

    deadline = time.monotonic() + float(timeout_s)
    # xatlas's epsilons are absolute: it sees the mesh centred and of unit size
    lo, hi = pos.min(axis=0), pos.max(axis=0)
    unit = (pos - 0.5 * (lo + hi)) / size
    best = None
    scales = UNIT_SCALES if fcs.shape[0] <= SCALE_RETRY_FACES else UNIT_SCALES[:1]
    for scale in scales:
        for chart in CHART_FALLBACKS:
            atlas = _fitting_attempt(unit * scale, fcs, resolution, pad, chart, deadline,
                                     float(timeout_s))
            atlas = dataclasses.replace(atlas, texels_per_unit=atlas.texels_per_unit * scale)
            if best is None or atlas.overlapping_faces < best.overlapping_faces:
                best = atlas
            if best.overlapping_faces == 0:
                break
        if best.overlapping_faces == 0:
            break
    lone = np.zeros(fcs.shape[0], bool)
    for _ in range(LONE_ROUNDS):  # last resort: chart the folded faces apart
        if best.overlapping_faces == 0:
            break
        lone |= uv_overlaps(best.uv, best.faces, resolution)
        atlas = _fitting_attempt(unit, fcs, resolution, pad, {}, deadline, float(timeout_s),
                                 lone)
        if atlas.overlapping_faces <= best.overlapping_faces:
            best = atlas
    return dataclasses.replace(best, texels_per_unit=best.texels_per_unit / size)


def _fitting_attempt(pos, fcs, resolution, pad, chart, deadline, timeout_s, lone=None
                     ) -> Atlas:
    """:func:`_attempt` with the padding asked for, else less (halved down to 0) when the
    charts do not fit one atlas at any density with it."""
    pads = sorted({pad, pad // 2, min(pad, 1), 0}, reverse=True)
    for i, p in enumerate(pads):
        try:
            return _attempt(pos, fcs, resolution, p, chart, deadline, timeout_s, lone)
        except _NoFit as exc:
            if i == len(pads) - 1:
                raise UnwrapError(str(exc)) from None
    raise AssertionError("unreachable")


def _attempt(pos, fcs, resolution, pad, chart, deadline, timeout_s, lone=None) -> Atlas:
    """One xatlas run with the given chart options, retried once on jittered positions
    when the child crashes."""
    crashes = []
    for attempt in range(2):
        p_in = pos if attempt == 0 else jitter(pos)
        out, why = _run_child(p_in, fcs, resolution, pad, chart, deadline - time.monotonic(),
                              timeout_s, lone)
        if out is not None:
            return _assemble(out, fcs, resolution, pad, chart, jittered=attempt == 1)
        crashes.append(why)
    raise UnwrapError(f"xatlas crashed on this mesh ({crashes[0]}) and again after jittering "
                      f"the positions by {JITTER:g} × the bounding box ({crashes[1]}); "
                      f"try simplifying or remeshing it")


def jitter(positions: np.ndarray) -> np.ndarray:
    """Positions moved by a seeded uniform offset of ≤ JITTER × bbox size per axis."""
    rng = np.random.default_rng(JITTER_SEED)
    return positions + rng.uniform(-1.0, 1.0, positions.shape) * (JITTER * _size(positions))


def _size(pos: np.ndarray) -> float:
    ext = float(np.ptp(pos, axis=0).max())
    return ext if ext > 0 else 1.0


def _child_command() -> list[str]:
    """Command line of the child process (the two npz paths are appended)."""
    return [sys.executable, "-m", "baker.pipeline.xatlas_child"]


def _run_child(pos, fcs, resolution, pad, chart, timeout, timeout_s, lone=None
               ) -> tuple[dict | None, str]:
    """Run xatlas in a child process.

    Returns (result arrays, "") or (None, why) for a crash; raises UnwrapError for a
    time-out or an error the child reported (those are not retried).
    """
    if timeout <= 0:
        raise UnwrapError(f"timeout_s={timeout_s:g} s was spent before the next xatlas try "
                          "(a crash retry or a chart-option fallback): simplify the mesh or "
                          "raise timeout_s")
    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[2])  # so the child finds this package
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    with scratch("crackbake-unwrap-") as tmp_path:   # swept if this process is killed
        tmp = str(tmp_path)
        src, dst = os.path.join(tmp, "in.npz"), os.path.join(tmp, "out.npz")
        np.savez(src, positions=pos, faces=fcs, resolution=resolution, padding=pad,
                 lone=np.zeros(fcs.shape[0], bool) if lone is None else lone,
                 **{"chart_" + k: v for k, v in chart.items()})
        try:
            proc = subprocess.run(_child_command() + [src, dst], env=env, capture_output=True,
                                  timeout=timeout, stdin=subprocess.DEVNULL, check=False)
        except subprocess.TimeoutExpired:
            raise UnwrapError(f"xatlas did not finish within timeout_s={timeout_s:g} s (dense "
                              f"closed meshes can take minutes); the child was killed: "
                              f"simplify the mesh or raise timeout_s") from None
        err = proc.stderr.decode(errors="replace").strip()
        if proc.returncode < 0:
            return None, f"killed by signal {-proc.returncode}"
        if proc.returncode == _EXIT_NO_FIT:
            raise _NoFit(f"xatlas failed: {err.splitlines()[-1] if err else 'no message'}")
        if proc.returncode == _EXIT_REPORTED:
            raise UnwrapError(f"xatlas failed: {err.splitlines()[-1] if err else 'no message'}")
        if proc.returncode != 0:
            last = err.splitlines()[-1] if err else "no message"
            return None, f"exit status {proc.returncode}: {last}"
        if not os.path.exists(dst):
            return None, "no result written"
        with np.load(dst) as z:
            return {k: z[k] for k in z.files}, ""


def _assemble(out: dict, fcs: np.ndarray, resolution: int, pad: int, chart: dict, *,
              jittered: bool) -> Atlas:
    vm = out["vmapping"].astype(np.int64)
    af = out["faces"].astype(np.int64).reshape(-1, 3)
    texel = out["texel"].astype(np.float64)
    if af.shape != fcs.shape or not np.array_equal(vm[af], fcs):
        raise UnwrapError("xatlas returned faces that do not match the input faces")
    uv = texel / resolution
    if uv.size and (uv.min() < 0.0 or uv.max() > 1.0):
        raise UnwrapError(f"xatlas placed uv outside [0, 1] ({uv.min():.4g}, {uv.max():.4g})")
    face_chart = _face_charts(out["vertex_chart"].astype(np.int64)[af[:, 0]])
    overlapping = int(uv_overlaps(uv, af, resolution).sum())
    return Atlas(vmapping=vm, faces=af, uv=uv, face_chart=face_chart,
                 charts=int(face_chart.max()) + 1, utilization=float(out["utilization"]),
                 resolution=resolution, padding_px=pad,
                 texels_per_unit=float(out["texels_per_unit"]), jittered=jittered,
                 chart_options=dict(chart), overlapping_faces=overlapping,
                 proxy_faces=int(out.get("proxy_faces", 0)))


def _face_charts(chart: np.ndarray) -> np.ndarray:
    """xatlas's chart of each face renumbered in order of first face.

    xatlas's own assignment, not connected components of the atlas mesh: xatlas grows
    charts across colocated vertices, so one chart can hold faces that share no atlas
    vertex (meshes already split along UV seams, like fuze.obj).
    """
    chart = chart.copy()
    lost = np.nonzero(chart == NO_CHART)[0]  # not expected (proxies chart them): one each
    chart[lost] = (chart[chart != NO_CHART].max() + 1 if lost.size < chart.size else 0) \
        + np.arange(lost.size)
    labels, first = np.unique(chart, return_index=True)
    renum = np.zeros(int(chart.max()) + 1, np.int64)
    renum[labels[np.argsort(first, kind="stable")]] = np.arange(labels.size)
    return renum[chart]


def uv_overlaps(uv: np.ndarray, faces: np.ndarray, resolution: int) -> np.ndarray:
    """Faces whose UV triangle overlaps another face's UV triangle.

    Parameters
    ----------
    uv : (K, 2) float — texture coordinates in [0, 1].
    faces : (M, 3) int — triangles indexing ``uv``.
    resolution : int — texture size; the tolerance :data:`OVERLAP_EPS` is in its texels.

    Returns
    -------
    (M,) bool — True where the triangle's interior meets another's by more than the
    tolerance (neighbours touching along an edge or a corner do not count).

    Notes
    -----
    Candidate pairs come from a uniform grid over the triangles' bounding boxes; each
    pair is decided exactly by the separating-axis test on the six edge normals.
    """
    tri = np.ascontiguousarray(np.asarray(uv, np.float64)[np.asarray(faces, np.int64)]
                               * resolution)
    return _overlaps_kernel(tri, OVERLAP_EPS)


_COMPILED: dict = {}


def _overlaps_kernel(tri: np.ndarray, eps: float) -> np.ndarray:
    """Compile :func:`_overlaps_py` with numba on first use (the xatlas child never
    needs it, so it does not pay numba's import)."""
    fn = _COMPILED.get("overlaps")
    if fn is None:
        import numba

        fn = _COMPILED["overlaps"] = numba.njit(cache=True)(_overlaps_py)
    return fn(tri, eps)


def _overlaps_py(tri, eps):
    """(M,) overlap flags of (M, 3, 2) triangles in texel units (see uv_overlaps)."""
    m = tri.shape[0]
    out = np.zeros(m, np.bool_)
    if m < 2:
        return out
    lo = np.empty((m, 2))
    hi = np.empty((m, 2))
    ext = np.empty(m)
    for f in range(m):
        for d in range(2):
            lo[f, d] = min(tri[f, 0, d], tri[f, 1, d], tri[f, 2, d])
            hi[f, d] = max(tri[f, 0, d], tri[f, 1, d], tri[f, 2, d])
        ext[f] = max(hi[f, 0] - lo[f, 0], hi[f, 1] - lo[f, 1])
    gx0, gy0 = lo[:, 0].min(), lo[:, 1].min()
    span = max(hi[:, 0].max() - gx0, hi[:, 1].max() - gy0)
    # cells about one typical triangle wide, at most 1024 across (bounds the entries a
    # large triangle makes)
    cell = max(np.median(ext), span / 1024.0, 1e-9)
    ny = int((hi[:, 1].max() - gy0) / cell) + 1
    count = 0
    for f in range(m):
        cx = int((hi[f, 0] - gx0) / cell) - int((lo[f, 0] - gx0) / cell) + 1
        cy = int((hi[f, 1] - gy0) / cell) - int((lo[f, 1] - gy0) / cell) + 1
        count += cx * cy
    keys = np.empty(count, np.int64)
    owner = np.empty(count, np.int64)
    i = 0
    for f in range(m):
        for x in range(int((lo[f, 0] - gx0) / cell), int((hi[f, 0] - gx0) / cell) + 1):
            for y in range(int((lo[f, 1] - gy0) / cell), int((hi[f, 1] - gy0) / cell) + 1):
                keys[i] = x * ny + y
                owner[i] = f
                i += 1
    order = np.argsort(keys, kind="mergesort")
    start = 0
    while start < count:
        stop = start
        while stop < count and keys[order[stop]] == keys[order[start]]:
            stop += 1
        for i in range(start, stop):
            f = owner[order[i]]
            for j in range(i + 1, stop):
                g = owner[order[j]]
                if (lo[f, 0] >= hi[g, 0] - eps or lo[g, 0] >= hi[f, 0] - eps
                        or lo[f, 1] >= hi[g, 1] - eps or lo[g, 1] >= hi[f, 1] - eps):
                    continue
                # separating-axis test on the six edge normals (touching = separated)
                separated = False
                for t in range(6):
                    p = f if t < 3 else g
                    k = t % 3
                    k1 = (k + 1) % 3
                    ax = tri[p, k1, 1] - tri[p, k, 1]
                    ay = tri[p, k, 0] - tri[p, k1, 0]
                    ln = (ax * ax + ay * ay) ** 0.5
                    if ln == 0.0:
                        continue
                    amin = bmin = np.inf
                    amax = bmax = -np.inf
                    for c in range(3):
                        pa = (tri[f, c, 0] * ax + tri[f, c, 1] * ay) / ln
                        pb = (tri[g, c, 0] * ax + tri[g, c, 1] * ay) / ln
                        amin = min(amin, pa)
                        amax = max(amax, pa)
                        bmin = min(bmin, pb)
                        bmax = max(bmax, pb)
                    if amax <= bmin + eps or bmax <= amin + eps:
                        separated = True
                        break
                if not separated:
                    out[f] = True
                    out[g] = True
        start = stop
    return out
