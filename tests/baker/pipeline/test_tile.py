"""Tileable crack materials baked on the flat torus (baker.pipeline.tile): every map of
every tiling preset is the same function on the torus wherever the border is drawn, the
whole tile is covered, the crack graph is periodic, and sizes are world sizes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from baker.app.api import bake_asset
from baker.package.gather import gather
from baker.pipeline import tile as tile_mod
from baker.pipeline import tile_cut
from baker.pipeline.maps import finish_maps
from baker.pipeline.simulate import post_process
from baker.pipeline.tile_draw import seam_steps
from sim import geometry, periodic

pytestmark = pytest.mark.usefixtures("gl")

#: Every preset that tiles, with a triangle count that keeps each bake under ~1 s here.
TILING = {"mud": 1500, "mud-jagged": 1500, "mud-curled": 1500, "crackle-glaze": 1500,
          "crackle-glass": 1500, "wood-grain": 1500, "image-stress": 1500}
RES = 256


@pytest.fixture(scope="module")
def tiles():
    return {name: bake_asset(None, name, seed=1, tile=True,
                             overrides=[f"tile.resolution={RES}", f"tile.triangles={n}"])
            for name, n in TILING.items()}


def _h(res):
    return geometry.mean_edge_length(res.positions, res.faces, res.period)


def _rolled_maps(baked, origin):
    """The preset's tile drawn with its border moved by ``origin`` (tile fractions)."""
    r = baked.result
    h = _h(r.sim)
    cracked = post_process(r.sim, r.settings, h)
    hw = r.maps["crack_mask"].texels.shape[:2]
    vals, cov = tile_mod.draw_tile(r.sim, cracked, r.settings, r.period, hw, origin)
    return finish_maps(vals, r.settings, h, wrap=True), cov


@pytest.mark.parametrize("name", list(TILING))
def test_every_map_is_the_same_on_the_torus_wherever_the_border_is(tiles, name):
    """Drawn with the border moved by half a tile, every map equals the tile rolled by
    half its size: the border is nowhere special (no seam), the fill and AO blur wrap."""
    r = tiles[name].result
    assert r.sim.crack_roots.shape[0] > 20, "the tile cracked"
    assert r.coverage.min() > 0.99  # the rasteriser wrapped: no hole along the border
    base, _ = _rolled_maps(tiles[name], (0.0, 0.0))
    moved, cov = _rolled_maps(tiles[name], (0.5, 0.5))
    assert cov.min() > 0.99
    for key, m in base.items():
        a = m.values()
        b = np.roll(moved[key].values(), (-RES // 2, -RES // 2), axis=(0, 1))
        scale = max(float(np.abs(a).max()), 1e-12)
        diff = np.abs(a - b) / scale
        assert diff.mean() < 2e-3 and np.quantile(diff, 0.999) < 0.1, key


def _seam_ratios(maps) -> list[float]:
    """Step across the wrap / mean interior step, per map and axis (maps whose interior
    is flat left out)."""
    out = []
    for m in maps:
        for wrap, interior, _ in seam_steps(m).values():
            if interior > 1e-9:
                out.append(wrap / interior)
    return out


def _bake_h(name: str, baked) -> float:
    """S's mean edge as the bake measured it: on the periodic mesh before cracking."""
    period = baked.result.period
    S = periodic.periodic_mesh(period, tile_mod.tile_edge(period, TILING[name]), seed=1)
    return periodic.crack_mesh(S, period).mean_edge_length


def _draw_maps(baked, h, res=None, resolution=None):
    """The record ``res`` (default: the shipped one) drawn with the border at the maps'
    border, as the bake draws it, before the cut."""
    r = baked.result
    res = r.sim if res is None else res
    settings = r.settings
    if resolution is not None:
        settings = dataclasses.replace(settings, resolution=resolution)
    hw = tile_mod.TileSpec(aspect="1:1", resolution=settings.resolution).map_size(settings)
    vals, cov = tile_mod.draw_tile(res, post_process(res, settings, h), settings, r.period, hw)
    return finish_maps(vals, settings, h, wrap=True), cov


@pytest.mark.parametrize("name", list(TILING))
def test_every_map_passes_the_seam_check(tiles, name):
    """The issue's check, literally: for every map of the tile, the mean absolute step
    across the wrap (last column → first, last row → first) is at most 1.2 × the mean step
    between neighbouring interior columns / rows.  The tile is cut where every map is
    smooth (baker.pipeline.tile_cut); without that, one crack along the cut fails it."""
    for key, m in tiles[name].result.maps.items():
        for axis, (wrap, interior, _) in seam_steps(m.texels).items():
            if interior > 1e-9:
                assert wrap <= 1.2 * interior, (key, axis, wrap / interior)


def test_every_map_passes_the_seam_check_at_512(tiles):
    """The same at 512²: every preset's crack record drawn at twice the resolution and cut."""
    for name, baked in tiles.items():
        maps, cov = _draw_maps(baked, _bake_h(name, baked), resolution=512)
        assert cov.min() > 0.99
        maps = tile_cut.roll_maps(maps, tile_cut.choose_cut(m.texels for m in maps.values()))
        for key, m in maps.items():
            assert m.texels.shape[:2] == (512, 512)
            for axis, (wrap, interior, _) in seam_steps(m.texels).items():
                if interior > 1e-9:
                    assert wrap <= 1.2 * interior, (name, key, axis, wrap / interior)


@pytest.mark.parametrize("name", list(TILING))
def test_the_shipped_record_drawn_again_gives_the_shipped_maps(tiles, name):
    """The crack record (cracks.json, the time-lapse frames) moved with the cut: drawn again
    with the tile's border at the maps' border it gives the shipped maps — which a drawing
    seam at the border, or a cut applied to the maps only, would break."""
    baked = tiles[name]
    again, _ = _draw_maps(baked, _bake_h(name, baked))
    for key, m in baked.result.maps.items():
        a, b = m.values(), again[key].values()
        scale = max(float(np.abs(a).max()), 1e-12)
        diff = np.abs(a - b) / scale  # float rounding of the moved positions: a quantisation
        # step here and there, a sample on the other side of a line's edge in a texel or two
        assert diff.mean() < 1e-4 and (diff > 0.02).mean() < 1e-4, key


def test_the_cut_is_what_passes_the_check(tiles, monkeypatch):
    """Cut at the simulation's own origin the mud tile fails the check (a crack runs along
    the cut); the chosen cut is those maps rolled by whole texels."""
    monkeypatch.setattr(tile_mod, "choose_cut", lambda maps: (0, 0))
    plain = bake_asset(None, "mud", seed=1, tile=True,
                       overrides=[f"tile.resolution={RES}", f"tile.triangles={TILING['mud']}"])
    maps = plain.result.maps
    assert max(_seam_ratios(m.texels for m in maps.values())) > 1.2
    cut = tile_cut.choose_cut(m.texels for m in maps.values())
    assert cut != (0, 0)
    for key, m in tile_cut.roll_maps(maps, cut).items():
        assert np.array_equal(m.texels, tiles["mud"].result.maps[key].texels), key


def test_the_seam_statistic_sees_a_real_seam(tiles):
    """The statistic has the power to see a seam: the maps of every tiling preset cropped
    to three quarters of the tile (a crop of a pattern does not tile) fail it."""
    maps = [m.texels for t in tiles.values() for m in t.result.maps.values()]
    ratios = _seam_ratios(maps)
    assert len(ratios) > 80 and max(ratios) <= 1.2
    seamed = [t[: RES * 3 // 4, : RES * 3 // 4] for t in maps]
    assert np.median(_seam_ratios(seamed)) > 1.2


def test_a_tile_without_periodic_copies_has_holes_and_moves_with_its_border(tiles,
                                                                          monkeypatch):
    """The checks above fail when the rasteriser does not wrap."""
    monkeypatch.setattr(tile_mod, "periodic_copies", lambda uv, attr: (uv, attr))
    _, cov = _rolled_maps(tiles["mud"], (0.5, 0.5))
    assert cov.min() < 0.9


def test_the_crack_graph_is_periodic(tiles):
    r = tiles["mud"].result
    g = gather(r).cracks
    L = np.asarray(r.period)
    assert g.period == r.period
    assert np.all((g.points[:, :2] >= 0) & (g.points[:, :2] < L))
    assert np.all((g.uv >= 0) & (g.uv < 1))
    a, b = g.points[g.edges[:, 0], :2], g.points[g.edges[:, 1], :2] + g.wrap * L
    h = _h(r.sim)
    assert np.linalg.norm(b - a, axis=1).max() < 3 * h  # every edge short once unwrapped
    crossing = np.any(g.wrap != 0, axis=1)
    assert crossing.sum() >= 4  # cracks cross the border …
    # … and go on from the other side at the same height: no crack ends at the border
    deg = np.bincount(g.edges.ravel(), minlength=len(g.points))
    near = np.any((g.points[:, :2] < 0.5 * h) | (g.points[:, :2] > L - 0.5 * h), axis=1)
    ends = np.flatnonzero(near & (deg == 1))
    assert ends.size <= max(1, int(0.1 * near.sum())), ends


def test_seeds_change_the_pattern_and_every_seed_tiles(tiles):
    other = bake_asset(None, "mud", seed=2, tile=True,
                       overrides=[f"tile.resolution={RES}", "tile.triangles=1500"])
    a = tiles["mud"].result.maps["crack_mask"].texels
    b = other.result.maps["crack_mask"].texels
    assert np.abs(a - b).mean() > 0.05
    assert other.result.coverage.min() > 0.99


def test_world_size_is_kept_when_the_resolution_changes():
    """Crack spacing and gap width are world lengths: at twice the resolution the same
    tile has the same crack fraction (the mask's mean) and the same crack record."""
    lo = bake_asset(None, "mud", seed=3, tile=True,
                    overrides=["tile.resolution=128", "tile.triangles=1500"]).result
    hi = bake_asset(None, "mud", seed=3, tile=True,
                    overrides=["tile.resolution=256", "tile.triangles=1500"]).result
    assert np.array_equal(lo.sim.crack_roots, hi.sim.crack_roots)
    ma, mb = lo.maps["crack_mask"].texels.mean(), hi.maps["crack_mask"].texels.mean()
    assert abs(ma - mb) < 0.1 * mb


def test_gap_width_is_set_apart_from_crack_spacing():
    """``tile.gap_width`` (world units) widens the gaps without changing the cracks."""
    base = ["tile.resolution=128", "tile.triangles=1500"]
    thin = bake_asset(None, "mud", seed=3, tile=True,
                      overrides=base + ["tile.gap_width=0.004"]).result
    wide = bake_asset(None, "mud", seed=3, tile=True,
                      overrides=base + ["tile.gap_width=0.012"]).result
    assert np.array_equal(thin.sim.crack_roots, wide.sim.crack_roots)  # same spacing
    assert np.isclose(wide.openings.max() / thin.openings.max(), 3.0, rtol=0.05)
    assert wide.maps["crack_mask"].texels.mean() > 2 * thin.maps["crack_mask"].texels.mean()


def test_a_wide_tile_is_twice_as_wide_in_the_world_and_in_texels():
    r = bake_asset(None, "mud", seed=1, tile=True,
                   overrides=["tile.aspect='2:1'", "tile.size=2.0", "tile.resolution=256",
                              "tile.triangles=2000"]).result
    assert r.period == (2.0, 1.0)
    assert r.maps["normal"].texels.shape == (128, 256, 3)
    assert r.coverage.min() > 0.99
    assert np.all(r.sim.positions[:, 0] < 2.0) and r.sim.positions[:, 0].max() > 1.5
    assert max(_seam_ratios(m.texels for m in r.maps.values())) <= 1.2  # cut on 2:1 too


def test_a_tile_keeps_the_presets_crack_events_per_triangle():
    """The glaze stops after ``sim.max_events``, counted for the preset's own mesh: a tile
    of fewer triangles gets proportionally fewer (crack spacing in edge lengths kept)."""
    from baker.app.presets import load_preset

    p = load_preset("crackle-glaze")
    n = p.bake.sim_triangles
    (same,) = tile_mod.tile_passes(p.passes(), p.bake, tile_mod.TileSpec())
    assert same.params.max_events == p.passes()[0].params.max_events == 2800
    (small,) = tile_mod.tile_passes(p.passes(), p.bake, tile_mod.TileSpec(triangles=n // 10))
    assert small.params.max_events == 280
    (tiny,) = tile_mod.tile_passes(p.passes(), p.bake, tile_mod.TileSpec(triangles=300))
    assert tiny.params == dataclasses.replace(p.passes()[0].params, max_events=42)


def test_a_tiny_glaze_tile_stops_at_its_event_budget():
    """300 triangles, seed 0: with the cup's 2,800 events the torus shattered until every
    failing node was blocked while the tension kept rising, and the run idled forever
    (here: until the relaxation-step cap, 2,683 events)."""
    r = bake_asset(None, "crackle-glaze", seed=0, tile=True,
                   overrides=["tile.resolution=64", "tile.triangles=300",
                              "sim.max_relax_steps=3000"]).result
    assert r.sim.stop_reason == "max_events"
    assert 42 <= r.sim.n_events < 150  # the budget, then finishing the tips (~60 here)
    assert r.sim.crack_roots.shape[0] < 300  # fewer crack edges than triangles
