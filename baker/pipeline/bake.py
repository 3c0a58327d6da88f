"""The baking pipeline: input mesh → simplified, unwrapped output mesh L → simulation on an
isotropic mesh S conforming to L → maps in L's atlas, all in memory.

    load (+ repair) → simplify (or keep) → unwrap L (or keep its UVs) → tangents →
    mesh L into S (lift S onto the input when L was simplified) → simulate on S →
    finish, widen, walls, curl → assemble S and the walls in L's UV space → rasterise
    (moderngl, EGL; every texel owned by one UV chart of L) → pad → maps

Nothing here knows about a particular material (the caller passes the simulation
:class:`~baker.pipeline.settings.Pass` es; presets do that) or writes a file: :func:`bake`
returns a :class:`BakeResult`, which :func:`baker.package.gather.gather` turns into an
asset package and :mod:`baker.formats` serialises.  The stages and the types between them
are described in docs/architecture.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim import SimResult

from . import pad, raster
from .assembly import crack_lines, surface_and_walls
from .charts import chart_owners, fill_faces_without_texels, padded_charts, uv_charts
from .lift import shading_normals
from .load import LoadedMesh, load_mesh
from .material_transfer import InputMaps, base_color_sources, transfer_material
from .maps import CH_AGE, CH_MASK, CH_NZ, N_CHANNELS, BakedMap, finish_maps
from .output_mesh import OutputMesh, output_mesh
from .settings import BakeSettings, Pass
from .simulate import post_process, simulate_on

#: Stage names passed to the ``progress`` hook, in order.
STAGES = ("load", "unwrap", "simulate", "post", "rasterize", "maps")


@dataclass(frozen=True)
class BakeResult:
    """What a bake produced, in memory.

    Attributes
    ----------
    name : the asset name (file names, node and prim names derive from it).
    L : the output mesh with its atlas and tangent frames.
    sim : the crack record on S (:class:`sim.SimResult`: positions, faces, crack edges
        with birth event, time and pass, the parameterisation into L).
    maps : map name → :class:`~baker.pipeline.maps.BakedMap` (every map of
        :data:`baker.pipeline.maps.MAPS`, with its colour space, encoding and range).
    coverage : (R, R) float32 fraction of each texel covered by the mesh's islands.
    openings : (E,) widest-gap opening of each crack edge after widening (mesh units; 0
        for thin-line cracks).
    settings : the settings of the bake.
    material : the input's own material in L's atlas
        (:class:`~baker.pipeline.material_transfer.InputMaps`), or None (no material, a
        ``keep_uvs`` bake, or ``preset_colors``).
    repairs : what loading repaired (counts).
    warnings : problems that did not stop the bake (e.g. overlapping UV charts).
    timings : stage → seconds.
    period : (Lx, Ly) for a tileable material (:func:`baker.pipeline.tile.bake_tile`: the
        maps are of the tile, ``sim`` lives on a flat torus, ``L`` is the 2 × 2 material
        sample), None for an asset.
    meters_per_unit : the input's unit in metres (glTF: 1.0), None when unknown.
    base_color_sources : per material of the input (and one entry for faces without),
        where the base colour came from: ``{"material": name or None, "faces": count,
        "source": "input texture" | "input factor" | "preset"}``
        (:func:`~baker.pipeline.material_transfer.base_color_sources`).
    charts : (R, R) int64 the UV chart of L owning each texel (−1: none;
        :mod:`baker.pipeline.charts`): every covered or padded texel holds only its
        chart's values.  None for a tileable material.
    """

    name: str
    L: OutputMesh
    sim: SimResult
    maps: dict[str, BakedMap]
    coverage: np.ndarray
    openings: np.ndarray
    settings: BakeSettings
    repairs: dict[str, int] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    timings: dict[str, float] = field(default_factory=dict)
    material: InputMaps | None = None
    period: tuple[float, float] | None = None
    meters_per_unit: float | None = None
    charts: np.ndarray | None = None
    base_color_sources: tuple[dict, ...] = ()


def bake(source: str | Path | LoadedMesh, *, passes: Sequence[Pass],
         settings: BakeSettings = BakeSettings(), seed: int = 0, name: str | None = None,
         fixed_selector: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
         progress: Callable[[str, dict], None] | None = None) -> BakeResult:
    """Bake crack maps for one asset (see the module docstring); writes nothing.

    Parameters
    ----------
    source : a mesh file (any format :func:`baker.pipeline.load.load_mesh` reads) or an
        already loaded mesh.
    passes : the simulation passes (several passes crack the same mesh, Fig. 9).
    settings : BakeSettings.
    seed : seed of the simulation (deterministic output).
    name : asset name (default: the mesh's name).
    fixed_selector : optional callable (positions, faces) → (N,) bool fixed mask on S.
    progress : optional callable ``progress(stage, info)``: called with each stage's name
        (:data:`STAGES`) as it starts (``info`` empty) and, during the simulation, with
        ``"event"`` and the :class:`sim.CrackEvent` as ``info["event"]``.
    """
    passes = list(passes)
    if not all(isinstance(p, Pass) for p in passes):
        raise ValueError("passes: expected a sequence of baker.pipeline.Pass")
    timings: dict[str, float] = {}

    def stage(stage_name):
        if progress is not None:
            progress(stage_name, {})

    stage("load")
    t = time.perf_counter()
    mesh = source if isinstance(source, LoadedMesh) else load_mesh(source)
    timings["load"] = time.perf_counter() - t
    warnings: list[str] = []
    stage("unwrap")
    L, simplified = output_mesh(mesh, settings, timings, warnings)
    stage("simulate")
    on_event = None if progress is None else (lambda ev: progress("event", {"event": ev}))
    res, h = simulate_on(L, mesh, simplified, settings, passes, seed, timings, fixed_selector,
                         on_event)

    stage("post")
    t = time.perf_counter()
    cracked = post_process(res, settings, h)
    timings["post"] = time.perf_counter() - t

    stage("rasterize")
    t = time.perf_counter()
    sign = 1.0 if settings.normal_convention == "opengl" else -1.0
    # the smooth surface S stands for: the input's interpolated normals where S was lifted
    smooth = shading_normals(res.positions, mesh.positions, mesh.faces) if simplified else None
    draw = surface_and_walls(L, res, cracked.positions, cracked.curl_height, cracked.walls,
                             sign, smooth)
    timings["assemble"] = time.perf_counter() - t
    t = time.perf_counter()
    # one owner per texel: L's chart there (by L's own triangles), so charts closer than a
    # texel (an input's own UVs) never share one, and S drawn past its chart's border
    # (widening) cannot take another chart's texels
    charts = uv_charts(L.atlas_faces, L.uv, L.vmapping)
    prior = chart_owners(L.atlas_faces, L.uv, charts, settings.resolution,
                         settings.supersample)
    ras = raster.rasterize(draw.uv, draw.attributes, draw.faces, settings.resolution,
                           supersample=settings.supersample, owner=charts[draw.l_face],
                           prior=prior)
    vals, cov, owner = ras.values, ras.coverage, ras.owner
    # faces of a texel or two whose simulation faces hit no sample: drawn conservatively
    # into the free texel nearest their UV centroid
    neutral = np.zeros(N_CHANNELS, np.float32)  # no crack, flat normal, zero heights
    neutral[CH_NZ] = 1.0
    left = fill_faces_without_texels(vals, cov, owner, L.atlas_faces, L.uv, charts, draw.uv,
                                     draw.attributes, draw.l_face, settings.supersample,
                                     neutral)
    if left.size:
        warnings.append(f"{mesh.source or mesh.name}: {left.size} output faces have no texel "
                        f"of their own in the {settings.resolution}² maps (every texel they "
                        f"touch belongs to another UV chart)")
    if settings.mask_mode == "lines" and res.crack_roots.shape[0]:
        lines = crack_lines(L, res, settings, charts, owner)
        vals[..., CH_MASK] = lines.coverage
        vals[..., CH_AGE] = lines.coverage * lines.values[..., 0]  # as walls: × coverage
    timings["rasterize"] = time.perf_counter() - t
    t = time.perf_counter()
    # padding that copies the border (bilinear footprint) but not the cracks along it
    vals = pad.dilate_crack_free(vals, cov, settings.padding, vals[..., CH_MASK],
                                 background=neutral, owner=owner)
    timings["pad"] = time.perf_counter() - t
    stage("maps")
    t = time.perf_counter()
    charts_map = padded_charts(owner, cov, settings.padding)
    maps = finish_maps(vals, settings, h, charts=charts_map, covered=cov > 0)
    timings["maps"] = time.perf_counter() - t
    material = None
    if not (settings.keep_uvs or settings.preset_colors):
        t = time.perf_counter()
        material = transfer_material(L, mesh, simplified, settings.resolution, settings.padding)
        timings["material"] = time.perf_counter() - t
    return BakeResult(name or mesh.name, L, res, maps, cov, cracked.openings, settings,
                      dict(mesh.repairs), tuple(warnings), timings, material,
                      meters_per_unit=settings.meters_per_unit if
                      settings.meters_per_unit is not None else mesh.meters_per_unit,
                      charts=charts_map, base_color_sources=base_color_sources(mesh, settings))

