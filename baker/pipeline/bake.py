"""The baking pipeline: input mesh → simplified, unwrapped output mesh L → simulation on a
refinement S of L → maps in L's atlas → texture files.

    load → simplify (or keep) → unwrap L (or keep its UVs) → refine L into S (lift S onto
    the input when L was simplified) → simulate on S → finish, widen, walls, curl →
    rasterise S and the walls in L's UV space (moderngl, EGL) → pad → write (OpenImageIO)

Nothing here knows about a particular material: the caller passes the simulation
parameters and stress fields (presets do that).  ``bake`` returns everything the
exporters need (L with its atlas and tangent frames, the written files, the crack
record) and the time of every stage.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter

from baker.formats import images as textures
from sim import CrackMesh, SimParams, SimResult, Simulation, StressField, finish_cracks, post

from . import maps, pad, raster
from .fields import AtlasBoundField
from .load import LoadedMesh, load_mesh
from .refine import lift, refine
from .simplify import simplify
from .tangents import tangent_frames
from .unwrap import unwrap


@dataclass(frozen=True)
class BakeSettings:
    """What to bake and how (geometry sizes are relative to S's mean edge length h).

    Attributes
    ----------
    resolution : texture size in texels (square).
    supersample : 1, 2 or 4 samples per texel side (anti-aliasing).
    output_faces : simplification target for L (faces), or None to keep the input mesh.
    keep_uvs : keep the input's own UVs (and mesh) as L instead of unwrapping.
    sim_triangles : target triangle count of the simulation mesh S.
    normal_convention : "opengl" (+Y, default) or "directx" (−Y).
    data_format : "png16" (16-bit PNG, normalised, range recorded) or "exr" (32-bit float,
        mesh units) for depth, height and curl.
    mask_mode : "gaps" (widened cracks with side walls) or "lines" (thin lines, glaze).
    line_width_px : crack line width for ``mask_mode="lines"`` (texels).
    max_gap : widest crack opening, × h (``sim.post.widen_to``).
    wall_depth : crack depth below the surface, × h.
    curl_lift, curl_falloff, curl_rings : curling of crack rims (Fig. 13); lift 0 = none.
    finish : finish cracks after the simulation (§5).
    ao_strength, ao_radius_px : ambient occlusion darkening from crack depth.
    padding_px : edge padding beyond islands, None = ``pad.padding_for(resolution)``.
    unwrap_timeout_s : time limit of the xatlas subprocess.
    """

    resolution: int = 2048
    supersample: int = 2
    output_faces: int | None = 2000
    keep_uvs: bool = False
    sim_triangles: int = 20000
    normal_convention: str = "opengl"
    data_format: str = "png16"
    mask_mode: str = "gaps"
    line_width_px: float = 2.0
    max_gap: float = 0.6
    wall_depth: float = 1.5
    curl_lift: float = 0.0
    curl_falloff: float = 0.5
    curl_rings: int = 3
    finish: bool = True
    ao_strength: float = 0.6
    ao_radius_px: float = 3.0
    padding_px: int | None = None
    unwrap_timeout_s: float = 120.0

    def __post_init__(self):
        def need(ok, name, what):
            if not ok:
                raise ValueError(f"BakeSettings.{name}: expected {what}, got {getattr(self, name)!r}")

        need(16 <= self.resolution <= 16384, "resolution", "a texture size in [16, 16384]")
        need(self.supersample in (1, 2, 4), "supersample", "1, 2 or 4")
        need(self.output_faces is None or self.output_faces >= 4, "output_faces", "None or ≥ 4")
        need(self.sim_triangles >= 8, "sim_triangles", "≥ 8")
        need(self.normal_convention in ("opengl", "directx"), "normal_convention",
             "'opengl' or 'directx'")
        need(self.data_format in ("png16", "exr"), "data_format", "'png16' or 'exr'")
        need(self.mask_mode in ("gaps", "lines"), "mask_mode", "'gaps' or 'lines'")
        need(self.line_width_px > 0, "line_width_px", "> 0")
        need(self.max_gap > 0 and self.wall_depth >= 0, "max_gap", "max_gap > 0, wall_depth ≥ 0")
        need(self.curl_lift >= 0 and 0 <= self.curl_falloff <= 1 and self.curl_rings >= 0,
             "curl_lift", "curl_lift ≥ 0, curl_falloff in [0, 1], curl_rings ≥ 0")
        need(0 <= self.ao_strength <= 1 and self.ao_radius_px >= 0, "ao_strength",
             "ao_strength in [0, 1], ao_radius_px ≥ 0")
        need(self.padding_px is None or self.padding_px >= 0, "padding_px", "None or ≥ 0")


@dataclass(frozen=True)
class BakeResult:
    """What a bake produced.

    Attributes
    ----------
    L : the output mesh with atlas and tangent frames (maps.OutputMesh).
    sim : the simulation result on S.
    files : map name → written path.
    ranges : map name → (min, max) in mesh units of data maps stored normalised in PNG.
    timings : stage → seconds (``write_<map>`` per file).
    coverage : (R, R) float32 fraction of each texel covered by the mesh's islands.
    openings : (E,) widest-gap opening of each crack edge after widening (mesh units; 0
        for thin-line cracks).
    settings : the settings of the bake.
    repairs : what loading repaired.
    warnings : problems that did not stop the bake (e.g. overlapping UV charts).
    """

    L: maps.OutputMesh
    sim: SimResult
    files: dict[str, Path]
    ranges: dict[str, tuple[float, float]]
    timings: dict[str, float]
    coverage: np.ndarray
    openings: np.ndarray
    settings: BakeSettings
    repairs: dict[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def _edge_for(positions: np.ndarray, faces: np.ndarray, n_triangles: int) -> float:
    """Edge length of equilateral triangles tiling the surface in ``n_triangles``."""
    p = positions[faces]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()
    return math.sqrt(4.0 * area / (math.sqrt(3.0) * n_triangles))


def output_mesh(mesh: LoadedMesh, settings: BakeSettings, timings: dict[str, float],
                warnings: list[str] | None = None) -> tuple[maps.OutputMesh, bool]:
    """L (simplified or kept) with its atlas; returns (L, simplified?).  Problems that do
    not stop the bake are appended to ``warnings``."""
    t = time.perf_counter()
    simplified = False
    if settings.keep_uvs:
        if mesh.uv is None:
            raise ValueError(f"{mesh.source}: keep_uvs needs a mesh with UVs; this one has none")
        pos, fcs, uv = mesh.positions, mesh.faces, mesh.uv
        # the simulation needs the welded surface: weld UV-split vertices by position
        _, weld = np.unique(np.round(pos, 12), axis=0, return_inverse=True)
        weld = weld.ravel()
        wpos = np.zeros((weld.max() + 1, 3))
        wpos[weld] = pos
        timings["unwrap"] = 0.0
        frames = tangent_frames(pos, fcs, uv, group=weld)
        return maps.OutputMesh(wpos, weld[fcs], fcs, uv, weld, frames), False
    pos, fcs = mesh.positions, mesh.faces
    if settings.output_faces is not None and fcs.shape[0] > settings.output_faces:
        pos, fcs = simplify(pos, fcs, target_faces=settings.output_faces)
        simplified = True
    timings["simplify"] = time.perf_counter() - t
    t = time.perf_counter()
    pad_px = settings.padding_px if settings.padding_px is not None else \
        pad.padding_for(settings.resolution)
    atlas = unwrap(pos, fcs, resolution=settings.resolution, padding_px=max(2, pad_px // 2),
                   timeout_s=settings.unwrap_timeout_s)
    timings["unwrap"] = time.perf_counter() - t
    if atlas.overlapping_faces and warnings is not None:
        # xatlas could not separate every chart: those faces share texels in every map
        warnings.append(f"{mesh.source or mesh.name}: {atlas.overlapping_faces} faces overlap "
                        f"in the UV atlas; their maps are shared")
    apos = pos[atlas.vmapping]
    frames = tangent_frames(apos, atlas.faces, atlas.uv, group=atlas.vmapping)
    return maps.OutputMesh(pos, fcs, atlas.faces, atlas.uv, atlas.vmapping, frames), simplified


def simulate_on(L: maps.OutputMesh, mesh: LoadedMesh, simplified: bool, settings: BakeSettings,
                passes: Sequence[tuple[SimParams, Sequence[StressField]]], seed: int,
                timings: dict[str, float], fixed_selector=None, on_event=None
                ) -> tuple[Simulation, float]:
    """Refine L into S, lift it onto the input when simplified, run the passes and finish.
    Returns the simulation and S's mean edge length."""
    t = time.perf_counter()
    # Bisection until every edge ≤ the target leaves edges of 0.5–1 × the target: correct
    # the target once or twice so S lands near the requested triangle count.
    edge = 1.4 * _edge_for(L.positions, L.faces, settings.sim_triangles)
    S = refine(L.positions, L.faces, edge)
    for _ in range(2):
        ratio = S.faces.shape[0] / settings.sim_triangles
        if 0.77 < ratio < 1.3 or (ratio <= 0.77 and S.faces.shape[0] <= L.faces.shape[0]):
            break
        edge *= math.sqrt(ratio)
        S = refine(L.positions, L.faces, edge)
    spos = S.positions
    if simplified:
        spos = lift(S, mesh.positions, mesh.faces)
    timings["refine"] = time.perf_counter() - t
    t = time.perf_counter()
    fixed = None if fixed_selector is None else fixed_selector(spos, S.faces)
    cm = CrackMesh(spos, S.faces, face_param=S.face_param, corner_bary=S.corner_bary,
                   fixed=fixed, condition_input=True)  # simplification leaves slivers
    sim = Simulation(cm, seed)
    param_uv = L.uv[L.atlas_faces]  # fields that need the output atlas bind to it here
    for params, fields, *reset in passes:  # (SimParams, fields[, reset_stress])
        fields = [f.bind_atlas(param_uv) if isinstance(f, AtlasBoundField) else f for f in fields]
        sim.run(params, fields, on_event, reset_stress=bool(reset and reset[0]))
    if settings.finish and passes:
        finish_cracks(sim, passes[-1][0])
    timings["simulate"] = time.perf_counter() - t
    return sim, cm.mean_edge_length


def bake(source: str | Path | LoadedMesh, out_dir: str | Path, *,
         passes: Sequence[tuple[SimParams, Sequence[StressField]]],
         settings: BakeSettings = BakeSettings(), seed: int = 0, name: str | None = None,
         fixed_selector=None, progress=None) -> BakeResult:
    """Bake crack maps for one asset (see the module docstring).

    Parameters
    ----------
    source : a mesh file (any format ``baker.load`` reads) or an already loaded mesh.
    out_dir : folder for the texture files (created if missing).
    passes : simulation passes, each (SimParams, fields) or (SimParams, fields,
        reset_stress) (Fig. 9: several passes on the same cracked mesh).
    settings : BakeSettings.
    seed : seed of the simulation (deterministic output).
    name : asset name used in file names (default: the mesh's name).
    fixed_selector : optional callable (positions, faces) → (N,) bool fixed mask on S.
    progress : optional callable ``progress(stage, info)``: called with each stage's name
        as it starts (``info`` empty) and, during the simulation, with ``"event"`` and the
        :class:`sim.CrackEvent` as ``info["event"]`` (for progress bars).
    """
    timings: dict[str, float] = {}

    def stage(name):
        if progress is not None:
            progress(name, {})

    stage("load")
    t = time.perf_counter()
    mesh = source if isinstance(source, LoadedMesh) else load_mesh(source)
    timings["load"] = time.perf_counter() - t
    name = name or mesh.name
    warnings: list[str] = []
    stage("unwrap")
    L, simplified = output_mesh(mesh, settings, timings, warnings)
    stage("simulate")
    on_event = None if progress is None else (lambda ev: progress("event", {"event": ev}))
    sim, h = simulate_on(L, mesh, simplified, settings, passes, seed, timings, fixed_selector,
                         on_event)
    res = sim.result()

    stage("post")
    t = time.perf_counter()
    if settings.mask_mode == "gaps" and res.crack_roots.shape[0]:
        wid = post.widen_to(res, settings.max_gap * h)
        walls = post.side_walls(res, wid, settings.wall_depth * h)
    else:
        wid, walls = None, None
    surface = res.positions if wid is None else wid.positions
    curl_h = np.zeros(res.positions.shape[0])
    if settings.curl_lift > 0 and wid is not None:
        c = post.curl(res, wid, settings.curl_lift, settings.curl_falloff, settings.curl_rings)
        surface, curl_h = c.positions, c.height
    timings["post"] = time.perf_counter() - t

    stage("rasterize")
    t = time.perf_counter()
    sign = 1.0 if settings.normal_convention == "opengl" else -1.0
    draw = maps.surface_and_walls(L, res, surface, curl_h, walls, sign)
    timings["assemble"] = time.perf_counter() - t
    t = time.perf_counter()
    R = settings.resolution
    ras = raster.rasterize(draw.uv, draw.attributes, draw.faces, R,
                           supersample=settings.supersample)
    vals, cov = ras.values, ras.coverage
    if settings.mask_mode == "lines" and res.crack_roots.shape[0]:
        vals[..., maps.CH_MASK] = _line_mask(L, res, settings)
    timings["rasterize"] = time.perf_counter() - t
    t = time.perf_counter()
    pad_px = settings.padding_px if settings.padding_px is not None else pad.padding_for(R)
    neutral = np.zeros(maps.N_CHANNELS, np.float32)  # no crack, flat normal, zero heights
    neutral[maps.CH_NZ] = 1.0
    vals = pad.dilate(vals, cov, pad_px, background=neutral)
    timings["pad"] = time.perf_counter() - t
    stage("write")
    t = time.perf_counter()
    files, ranges = write_maps(Path(out_dir), name, vals, settings, h, timings)
    timings["write"] = time.perf_counter() - t
    openings = post.crack_openings(res, wid.positions) if wid is not None else \
        np.zeros(res.crack_roots.shape[0])
    return BakeResult(L, res, files, ranges, timings, cov, openings, settings,
                      dict(mesh.repairs), tuple(warnings))


def _line_mask(L: maps.OutputMesh, res: SimResult, settings: BakeSettings) -> np.ndarray:
    """Thin anti-aliased crack lines (§5, glaze) drawn in UV space."""
    faces = res.faces
    uv0 = np.einsum("mkj,mjd->mkd", res.corner_bary, L.uv[L.atlas_faces[res.face_param]])
    seg_uv = []
    lookup: dict[tuple[int, int], tuple[int, int, int]] = {}
    for f, tri in enumerate(faces.tolist()):
        for k in range(3):
            a, b = tri[k], tri[(k + 1) % 3]
            lookup.setdefault((a, b), (f, k, (k + 1) % 3))
    for a, b in res.crack_side_a.tolist():
        hit = lookup.get((a, b)) or lookup.get((b, a))
        if hit is None:
            continue
        f, i, j = hit
        seg_uv.append((uv0[f, i], uv0[f, j]) if (a, b) in lookup else (uv0[f, j], uv0[f, i]))
    pts = np.asarray(seg_uv, np.float64).reshape(-1, 2)
    idx = np.arange(pts.shape[0], dtype=np.int64).reshape(-1, 2)
    return raster.rasterize_lines(pts, idx, settings.resolution, settings.line_width_px,
                                  supersample=settings.supersample)


def write_maps(out: Path, name: str, vals: np.ndarray, settings: BakeSettings, h: float,
               timings: dict[str, float] | None = None
               ) -> tuple[dict[str, Path], dict[str, tuple[float, float]]]:
    """Encode and write every map; returns the files and the ranges of normalised maps
    (and adds ``write_<map>`` seconds to ``timings``)."""
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, Path] = {}
    ranges: dict[str, tuple[float, float]] = {}
    mask = np.clip(vals[..., maps.CH_MASK], 0.0, 1.0)
    n = vals[..., maps.CH_NX:maps.CH_NZ + 1]
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    depth = np.maximum(vals[..., maps.CH_DEPTH], 0.0)
    curl = np.maximum(vals[..., maps.CH_CURL], 0.0)
    height = curl - depth + vals[..., maps.CH_DETAIL]
    dmax = max(settings.wall_depth * h, 1e-12)
    occ = mask * (0.5 + 0.5 * np.clip(depth / dmax, 0, 1))
    if settings.ao_radius_px > 0:
        occ = np.maximum(occ, gaussian_filter(occ, settings.ao_radius_px * settings.resolution / 2048))
    ao = 1.0 - settings.ao_strength * np.clip(occ, 0.0, 1.0)

    jobs = [("crack_mask", "png", textures.write_png8, mask[..., None]),
            ("normal", "png", textures.write_png8, np.clip(0.5 * n + 0.5, 0, 1)),
            ("ao", "png", textures.write_png8, ao[..., None]),
            ("crack_age", "png", textures.write_png16, np.clip(vals[..., maps.CH_AGE], 0, 1)),
            ("cell_id", "png", textures.write_png16, np.clip(vals[..., maps.CH_CELL], 0, 1))]
    for key, arr in (("depth", depth), ("curl", curl), ("height", height)):
        if settings.data_format == "exr":
            jobs.append((key, "exr", textures.write_exr, arr.astype(np.float32)))
        else:
            lo, hi = float(arr.min()), float(arr.max())
            ranges[key] = (lo, hi)
            jobs.append((key, "png", textures.write_png16,
                         (arr - lo) / (hi - lo) if hi > lo else np.zeros_like(arr)))

    def put(job):
        key, ext, writer, arr = job
        t = time.perf_counter()
        writer(out / f"{name}_{key}.{ext}", arr, "linear")
        return key, out / f"{name}_{key}.{ext}", time.perf_counter() - t

    # encoding dominates and OpenImageIO releases the GIL: two writers at a time
    with ThreadPoolExecutor(max_workers=2) as pool:
        for key, p, dt in pool.map(put, jobs):
            files[key] = p
            if timings is not None:
                timings[f"write_{key}"] = dt
    return files, ranges
