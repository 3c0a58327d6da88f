"""Gathering the asset package from a bake (baker.package.gather): pure, every file named by
the engine profile, composed textures made from the values the shipped maps store, the
normal convention flipped exactly, the crack graph on the output surface, time-lapse
frames from the crack record."""

from __future__ import annotations

import os
import re

import numpy as np
import pytest
from conftest import REPO

from baker.formats.images import stored_values
from baker.package.gather import gather
from baker.package.profiles import DATA_MAPS, KEYS, PROFILES, get_profile


def names(pkg) -> set[str]:
    return {t.file for t in pkg.textures()}


def test_gather_is_pure_and_ships_the_bake(tile_bake, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    pkg = gather(tile_bake)
    assert os.listdir(tmp_path) == [], "gather wrote a file"
    assert pkg.name == pkg.file_stem == "tile"
    assert names(pkg) == {"tile_BaseColor.png", "tile_Normal.png",
                          "tile_OcclusionRoughnessMetallic.png", "tile_depth.png",
                          "tile_height.png", "tile_curl.png", "tile_crack_age.png",
                          "tile_cell_id.png", "tile_crack_mask.png"}
    assert list(pkg.data_maps) == list(DATA_MAPS)
    assert pkg.maps.height is pkg.data_maps["height"]
    lo, hi = tile_bake.maps["height"].range
    assert (pkg.maps.height_offset, pkg.maps.height_scale) == (lo, hi - lo)
    for k in DATA_MAPS:   # the data maps are the bake's own texels
        assert pkg.data_maps[k].pixels is tile_bake.maps[k].texels
    L = tile_bake.L
    np.testing.assert_array_equal(pkg.positions, L.positions[L.vmapping])
    np.testing.assert_array_equal(pkg.uv, L.uv)


def test_composed_textures_match_the_shipped_maps_texel_for_texel(tile_bake):
    pkg = gather(tile_bake, profile="unity")
    ao = stored_values(tile_bake.maps["ao"].texels, "png8")[..., 0]
    mask = stored_values(tile_bake.maps["crack_mask"].texels, "png8")[..., 0]
    orm = pkg.maps.orm.pixels
    np.testing.assert_array_equal(stored_values(orm, "png8")[..., 0], ao)   # R = the AO map
    mm = pkg.data_maps["mask_map"].pixels
    assert pkg.data_maps["mask_map"].file == "tile_MaskMap.png" and mm.shape[2] == 4
    np.testing.assert_array_equal(mm[..., 2], mask)                        # B = crack mask
    np.testing.assert_array_equal(mm[..., 1], orm[..., 0])                 # G = AO
    np.testing.assert_allclose(mm[..., 3], 1 - orm[..., 1], atol=1e-7)     # A = smoothness


def test_base_color_darkens_in_cracks(tile_bake):
    base = gather(tile_bake).maps.base_color
    assert base.colorspace == "sRGB" and base.role == "base colour"
    mask = tile_bake.maps["crack_mask"].texels[..., 0]
    lum = base.pixels[..., :3].mean(axis=2)
    assert lum[mask > 0.9].mean() < 0.6 * lum[mask < 0.05].mean()


def test_unreal_names_every_file_and_flips_the_normal(tile_bake):
    gl, dx = gather(tile_bake), gather(tile_bake, profile="unreal")
    assert dx.file_stem == "SM_tile" and dx.name == "tile"
    assert names(dx) == {"T_tile_D.png", "T_tile_N.png", "T_tile_ORM.png", "T_tile_Mask.png",
                         "T_tile_Depth.png", "T_tile_H.png", "T_tile_Curl.png",
                         "T_tile_Age.png", "T_tile_CellID.png"}
    assert dx.maps.normal_green_down and not gl.maps.normal_green_down
    q_gl = np.rint(stored_values(gl.maps.normal.pixels, "png8") * 255)
    q_dx = np.rint(stored_values(dx.maps.normal.pixels, "png8") * 255)
    np.testing.assert_array_equal(q_dx[..., [0, 2]], q_gl[..., [0, 2]])
    # n_y → −n_y: the decoded green channels mirror each other to within a quantisation step
    assert np.abs((q_dx[..., 1] - 127.5) + (q_gl[..., 1] - 127.5)).max() <= 1
    flat = np.abs(tile_bake.maps["normal"].texels[..., 1] - 0.5) < 1e-7
    assert flat.mean() > 0.3      # crack-free texels: flat (128, 128, 255) in both conventions
    assert (q_gl[..., 1][flat] == 128).all() and (q_dx[..., 1][flat] == 128).all()
    with pytest.raises(ValueError, match="profile"):
        gather(tile_bake, profile="cryengine")


def test_crack_graph_lies_on_the_output_surface(tile_bake):
    g = gather(tile_bake).cracks
    res = tile_bake.sim
    assert len(g.edges) == res.crack_roots.shape[0] > 0 and g.events == res.n_events
    assert np.abs(g.points[:, 2]).max() < 1e-6, "crack points must lie on the output surface"
    assert g.birth_time.min() >= 0 and g.birth_time.max() == 1 and g.birth_event.min() >= 1
    assert (g.opening >= 0).all() and g.opening.max() > 0
    free = g.points[g.boundary == "free"]
    assert len(free), "cracks of an open tile reach its free boundary"
    assert np.all(np.abs(free[:, :2]).max(axis=1) > 0.5 - 1e-6)


def test_time_lapse_frames_replay_the_crack_record(tile_bake):
    pkg = gather(tile_bake, frames=4)
    assert [t.file for t in pkg.frames] == [f"tile_frame_{k:03d}.png" for k in (1, 2, 3, 4)]
    covered = [t.pixels.sum() for t in pkg.frames]
    assert covered == sorted(covered) and covered[0] < covered[-1], "cracks only grow"
    mask = stored_values(tile_bake.maps["crack_mask"].texels, "png8")
    np.testing.assert_array_equal(pkg.frames[-1].pixels, mask)       # the last is the mask
    assert gather(tile_bake, profile="unreal", frames=1).frames[0].file == "T_tile_Mask_F001.png"


def test_readme_profile_table_matches_the_profiles():
    """The README's profile table is the one documented list of every file name."""
    text = (REPO / "README.md").read_text()
    table = text[text.index("| file | khronos"):].split("\n\n")[0].splitlines()
    header = [c.strip() for c in table[0].strip("|").split("|")]
    assert header[1:] == list(PROFILES)
    rows = {}
    for line in table[2:]:
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = cells[1:]
    labels = {"mesh": "mesh", "base_color": "base colour", "normal": "normal", "orm": "ORM",
              "mask_map": "HDRP mask map", "crack_mask": "crack mask", "depth": "depth",
              "height": "height", "curl": "curl", "crack_age": "crack age",
              "cell_id": "cell id", "frame": "frame k"}
    assert set(labels) == set(KEYS)
    for key, label in labels.items():
        for prof, cell in zip(PROFILES.values(), rows[label]):
            shown = re.sub(r"[`\\]", "", cell)
            expected = "—" if prof.names[key] is None else prof.stem(key, "<a>", 1)
            assert shown == expected, (label, prof.name, shown, expected)
    conventions = dict(zip(PROFILES, rows["normal green"]))
    for name, cell in conventions.items():
        assert ("DirectX" in cell) == (get_profile(name).normal_convention == "directx")


def test_the_base_colour_of_an_8_bit_mask_is_looked_up_exactly():
    """The preset's colours depend on the mask only: an 8-bit mask is composed once per
    level and looked up, bit for bit what composing every texel gives (a mask off the 8-bit
    levels takes that path)."""
    from baker.package import material as mat

    rng = np.random.default_rng(3)
    levels = (rng.integers(0, 256, (64, 48)) / 255.0).astype(np.float32)
    colors = mat.MaterialColors()
    assert mat._levels_8bit(levels) is not None
    looked_up = mat.compose_base_color(levels, colors)
    assert looked_up.dtype == np.float32 and looked_up.shape == (64, 48, 3)
    np.testing.assert_array_equal(looked_up, mat._preset_base_color(levels, colors))
    off = levels + np.float32(1e-4)
    assert mat._levels_8bit(off) is None
    np.testing.assert_array_equal(mat.compose_base_color(off, colors),
                                  mat._preset_base_color(off, colors))
