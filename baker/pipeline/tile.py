"""Tileable crack materials: the simulation on a flat torus, baked to maps of the tile.

    simulate on a periodic S (sim: ``period=(Lx, Ly)``) → finish, widen, walls, curl →
    draw S at its unwrapped corners with periodic copies (:mod:`.tile_draw`) →
    rasterise the tile [0, Lx) × [0, Ly) → fill the few uncovered texels on the torus →
    maps (the AO blur wraps) → cut the torus where every map is smooth (:mod:`.tile_cut`:
    maps rolled by whole texels, the crack record moved with them)

No input mesh: the tile is the domain.  Sizes are physical: :class:`TileSpec` gives the
tile's size in world units and the simulation's triangle count, so S's mean edge h — and
with it the crack spacing and the gap width ``max_gap · h`` — are world lengths that do
not change with the resolution; ``gap_width`` sets the gap in world units instead, so crack
width and crack spacing are set apart.  The seed changes the pattern (mesh and
simulation); the torus has no border, so no seed can break the tiling.

The :class:`~baker.pipeline.bake.BakeResult` of a tile has ``period`` set and, as its
output mesh L, the material sample: a 2 × 2 tiled plane (UVs 0…2, the writers' REPEAT
sampler) in the xz-plane facing +y, so the seams can be inspected in any glTF or USD
viewer.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from sim import periodic

from . import raster
from .assembly import crack_line_segments, surface_and_walls
from .maps import CH_AGE, CH_MASK, CH_NZ, N_CHANNELS, finish_maps
from .output_mesh import OutputMesh
from .params import FieldError, check_params, param
from .settings import BakeSettings, Pass
from .simulate import post_process
from .tangents import tangent_frames
from .tile_cut import choose_cut, roll, roll_maps, shift_record
from .tile_draw import fill_uncovered, periodic_copies, periodic_segments, unwrapped_param_mesh

ASPECTS = ("1:1", "2:1")
#: Edges across the tile's short side the periodic mesh needs at least (sim.periodic).
MIN_EDGES_PER_PERIOD = periodic.MIN_EDGES_PER_PERIOD


def min_triangles(ratio: int) -> int:
    """The fewest simulation triangles of a tile ``ratio`` : 1 (:func:`tile_edge` ≤ the
    short side / :data:`MIN_EDGES_PER_PERIOD`), rounded up."""
    return math.ceil(4.0 * ratio * MIN_EDGES_PER_PERIOD ** 2 / math.sqrt(3.0) * 1.001)


@dataclass(frozen=True)
class TileSpec:
    """A tile: the ``[tile]`` table of a preset.

    size : the tile's width Lx in world units (its height Ly = size / aspect).
    aspect : "1:1" (square) or "2:1" (twice as wide as high; the maps too).
    resolution : map width in texels (height = width / aspect); None: ``bake.resolution``.
    triangles : simulation triangle count; None: ``bake.sim_triangles``.
    gap_width : widest crack opening in world units; None: ``bake.max_gap`` × h (h the
        simulation mesh's mean edge).  Sets crack width apart from crack spacing (which
        the triangle count and toughness set); the wall depth keeps its ratio to it.
    """

    size: float = param(1.0, gt=0)
    aspect: str = param("1:1", choices=ASPECTS)
    resolution: int | None = param(None, ge=16, le=16384, optional=True)
    triangles: int | None = param(None, ge=64, optional=True)
    gap_width: float | None = param(None, gt=0, optional=True)

    def __post_init__(self):
        check_params(self)
        if self.aspect == "2:1" and self.resolution is not None and self.resolution % 2:
            raise FieldError(f"TileSpec.resolution: expected an even width for aspect 2:1, "
                             f"got {self.resolution!r}", "resolution")
        if self.triangles is not None:
            least = min_triangles(self.ratio)
            if self.triangles < least:
                raise FieldError(f"TileSpec.triangles: expected ≥ {least} for aspect "
                                 f"{self.aspect} (the torus needs {MIN_EDGES_PER_PERIOD:g} edges "
                                 f"across its short side), got {self.triangles!r}", "triangles")

    @property
    def period(self) -> tuple[float, float]:
        """(Lx, Ly) in world units."""
        return (float(self.size), float(self.size) / self.ratio)

    @property
    def ratio(self) -> int:
        return 2 if self.aspect == "2:1" else 1

    def map_size(self, settings: BakeSettings) -> tuple[int, int]:
        """(H, W) of the tile's maps."""
        w = self.resolution if self.resolution is not None else settings.resolution
        w -= w % self.ratio
        return (w // self.ratio, w)


def sample_plane(period: tuple[float, float], copies: int = 2) -> OutputMesh:
    """The material sample: ``copies`` × ``copies`` tiles on one plane (UVs 0…copies,
    (copies + 1)² vertices), in the xz-plane facing +y (glTF's up), centred at the
    origin; tile x → world x, tile y (v) → world z."""
    lx, ly = period
    n = copies + 1
    i, j = np.meshgrid(np.arange(n), np.arange(n))  # j: rows (v), i: columns (u)
    uv = np.stack([i.ravel(), j.ravel()], axis=1).astype(np.float64)
    pos = np.stack([uv[:, 0] * lx - 0.5 * copies * lx, np.zeros(n * n),
                    uv[:, 1] * ly - 0.5 * copies * ly], axis=1)
    q = (j[:-1, :-1] * n + i[:-1, :-1]).ravel()
    # wound to face +y: (x, z) = (u, v) is a reflection of the tile's (x, y)
    faces = np.concatenate([np.stack([q, q + n + 1, q + 1], axis=1),
                            np.stack([q, q + n, q + n + 1], axis=1)]).astype(np.int64)
    frames = tangent_frames(pos, faces, uv)
    return OutputMesh(pos, faces, faces.copy(), uv, np.arange(n * n, dtype=np.int64), frames)


def tile_settings(settings: BakeSettings, tile: TileSpec, h: float | None = None
                  ) -> BakeSettings:
    """The bake settings of a tile: the map width, the triangle count and (given S's mean
    edge ``h``) the gap width of ``tile`` in place of the preset's."""
    hw = tile.map_size(settings)
    kw = {"resolution": hw[1], "output_faces": None, "keep_uvs": False}
    if tile.triangles is not None:
        kw["sim_triangles"] = tile.triangles
    if tile.gap_width is not None and h is not None:
        gap = tile.gap_width / h
        kw.update(max_gap=gap, wall_depth=settings.wall_depth * gap / settings.max_gap,
                  min_gap=min(settings.min_gap, 0.99 * gap))
    return dataclasses.replace(settings, **kw)


def tile_passes(passes: Sequence[Pass], settings: BakeSettings, tile: TileSpec) -> list[Pass]:
    """The passes of a tile: each pass's event budget (``sim.max_events``, the glaze's stop)
    scaled by ``tile.triangles / bake.sim_triangles`` (at least 1), so a tile keeps the
    preset's crack events per simulated triangle — its crack spacing in edge lengths, as for
    every preset that runs until it relaxes.  Without it a small tile crammed the preset's
    whole budget into a few hundred triangles: 2,800 glaze events on a 300-triangle torus
    shatter it (more crack edges than it had edges) until every failing node is blocked,
    while the stress rate keeps every node failing, so the run idled forever.  The
    preset's own triangle count (``tile.triangles`` unset) keeps its budget exactly."""
    if tile.triangles is None or tile.triangles == settings.sim_triangles:
        return list(passes)
    ratio = tile.triangles / settings.sim_triangles
    return [dataclasses.replace(p, params=dataclasses.replace(
        p.params, max_events=max(1, round(p.params.max_events * ratio)))) for p in passes]


def tile_edge(period: tuple[float, float], triangles: int) -> float:
    """Edge length of equilateral triangles tiling the Lx × Ly tile in ``triangles``
    (:func:`sim.periodic.edge_for_triangles`)."""
    return periodic.edge_for_triangles(period, triangles)


def draw_tile(res, cracked, settings: BakeSettings, period: tuple[float, float],
              hw: tuple[int, int], origin: tuple[float, float] = (0.0, 0.0)
              ) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise a periodic crack record into the tile: (H, W, N_CHANNELS) values with
    the uncovered texels filled on the torus, and the (H, W) coverage.

    ``origin`` shifts the drawing by that fraction of the tile (UV units): drawn at
    (½, ½), a tile is the one drawn at (0, 0) rolled by half its size — the border is
    nowhere special (the tests check it).
    """
    sign = 1.0 if settings.normal_convention == "opengl" else -1.0
    L, res_t = unwrapped_param_mesh(res, period)
    draw = surface_and_walls(L, res_t, cracked.positions, cracked.curl_height, cracked.walls,
                             sign, period=period)
    shift = np.asarray(origin, np.float64)
    uv, attr = periodic_copies(draw.uv + shift, draw.attributes)
    faces = np.arange(uv.shape[0], dtype=np.int64).reshape(-1, 3)
    ras = raster.rasterize(uv, attr, faces, hw, supersample=settings.supersample)
    vals, cov = ras.values, ras.coverage
    if settings.mask_mode == "lines" and res.crack_roots.shape[0]:
        pts, idx, age = crack_line_segments(L, res_t)
        pts = pts + shift
        margin = (0.5 * settings.line_width_px + 1.0) / min(hw)
        pts, idx, age = periodic_segments(pts, idx, age, margin)
        # where lines overlap (junctions) a sample keeps the last-drawn segment's age: draw
        # bodies and caps in the order of age (ties have equal values), not in the order of
        # the border's copies, which moves with the border
        order = np.argsort(age[:, 0], kind="stable")
        pts, age = pts[idx[order].ravel()], age[order]
        idx = np.arange(pts.shape[0], dtype=np.int64).reshape(-1, 2)
        lines = raster.rasterize_line_values(pts, idx, age, hw, settings.line_width_px,
                                             supersample=settings.supersample)
        vals[..., CH_MASK] = lines.coverage
        vals[..., CH_AGE] = lines.coverage * lines.values[..., 0]
    neutral = np.zeros(N_CHANNELS, np.float32)  # no crack, flat normal, zero heights
    neutral[CH_NZ] = 1.0
    return fill_uncovered(vals, cov, neutral, settings.padding), cov


def bake_tile(*, passes: Sequence[Pass], settings: BakeSettings = BakeSettings(),
              tile: TileSpec = TileSpec(), seed: int = 0, name: str = "tile",
              progress: Callable[[str, dict], None] | None = None):
    """Bake a tileable crack material (see the module notes); writes nothing.

    Parameters
    ----------
    passes : the simulation passes (their fields must be periodic: the presets check).
    settings : the preset's bake settings (:func:`tile_settings` puts the tile's in).
    tile : the tile (size, aspect, resolution, triangles, gap width).
    seed : seed of the mesh and the simulation.
    name : the material's name.
    progress : as :func:`baker.pipeline.bake.bake`.

    Returns
    -------
    BakeResult
        ``period`` (Lx, Ly) set, ``L`` the 2 × 2 material sample, maps of the tile,
        ``coverage`` of the tile (≈ 1 everywhere), ``sim`` the crack record on the torus
        (positions in [0, Lx) × [0, Ly), moved with the maps' cut: drawn again with
        :func:`draw_tile` it gives the maps).
    """
    from .bake import BakeResult
    from .tile_sim import simulate_tile

    passes = list(passes)
    if not all(isinstance(p, Pass) for p in passes):
        raise ValueError("passes: expected a sequence of baker.pipeline.Pass")
    if not isinstance(tile, TileSpec):
        raise ValueError(f"tile: expected a baker.pipeline.tile.TileSpec, got "
                         f"{type(tile).__name__}")
    timings: dict[str, float] = {}

    def stage(stage_name):
        if progress is not None:
            progress(stage_name, {})

    period = tile.period
    passes = tile_passes(passes, settings, tile)
    settings = tile_settings(settings, tile)
    stage("load")
    stage("unwrap")
    stage("simulate")
    on_event = None if progress is None else (lambda ev: progress("event", {"event": ev}))
    res, h = simulate_tile(period, settings, passes, seed, timings, on_event)
    settings = tile_settings(settings, tile, h)

    stage("post")
    t = time.perf_counter()
    cracked = post_process(res, settings, h)
    timings["post"] = time.perf_counter() - t

    stage("rasterize")
    t = time.perf_counter()
    hw = tile.map_size(settings)
    vals, cov = draw_tile(res, cracked, settings, period, hw)
    timings["rasterize"] = time.perf_counter() - t
    stage("maps")
    t = time.perf_counter()
    maps = finish_maps(vals, settings, h, wrap=True)
    timings["maps"] = time.perf_counter() - t
    t = time.perf_counter()
    cut = choose_cut(m.texels for m in maps.values())
    maps, cov, res = roll_maps(maps, cut), roll(cov, cut), shift_record(res, cut, hw)
    timings["cut"] = time.perf_counter() - t
    return BakeResult(name, sample_plane(period), res, maps, cov, cracked.openings, settings,
                      {}, (), timings, period=period)
