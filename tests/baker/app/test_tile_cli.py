"""``crackbake bake --tile``: a tileable material end to end — the maps, the 2 × 2 glTF
sample (UVs 0…2, REPEAT) and the USD material, validators clean, periodic cracks.json;
the refusals are one line with exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from conftest import egl_or_skip

from baker.app.cli import main
from baker.formats.gltf_read import read_gltf
from baker.formats.images import read_image

TINY = ["--set", "tile.resolution=128", "--set", "tile.triangles=1200", "--quiet"]


@pytest.fixture(scope="module")
def mud_tile(tmp_path_factory):
    egl_or_skip()
    out = tmp_path_factory.mktemp("tile")
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["bake", "--preset", "mud", "--tile", "--out", str(out), "--json", *TINY])
    assert rc == 0
    return json.loads(buf.getvalue())


def test_tile_writes_maps_a_gltf_sample_and_a_usd_material(mud_tile):
    folder = Path(mud_tile["out"])
    assert folder.name == "mud" and mud_tile["tile"] == [1.0, 1.0]
    assert set(mud_tile["assets"]) == {"glb", "usda"}
    for stem in ("BaseColor", "Normal", "OcclusionRoughnessMetallic", "crack_mask", "depth",
                 "height", "curl", "crack_age", "cell_id"):
        img = read_image(folder / f"mud_{stem}.png")[0]
        assert img.shape[:2] == (128, 128), stem
    g = read_gltf(mud_tile["assets"]["glb"])
    prim = g.doc["meshes"][0]["primitives"][0]
    uv = g.accessor(prim["attributes"]["TEXCOORD_0"])
    assert uv.min() == 0.0 and uv.max() == 2.0                # 2 × 2 tiles
    assert g.doc["samplers"] == [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497,
                                  "wrapT": 10497}]            # REPEAT
    doc = json.loads(Path(mud_tile["cracks"]).read_text())
    assert doc["period"] == [1.0, 1.0]
    assert any(e["wrap"] != [0, 0] for e in doc["edges"])    # cracks cross the border
    for v in doc["vertices"]:
        assert 0.0 <= v["uv"][0] < 1.0 and 0.0 <= v["uv"][1] < 1.0


def test_tile_sample_passes_the_validators(mud_tile, gltf_validator):
    from baker.formats.gltf_validate import validate_gltf
    from baker.formats.usd_validate import validate_usd

    rep = validate_gltf(Path(mud_tile["assets"]["glb"]))
    assert (rep.errors, rep.warnings) == (0, 0), rep.messages
    assert validate_usd(Path(mud_tile["assets"]["usda"])).errors == []


def test_tile_with_an_input_mesh_is_a_usage_error(tmp_path, capsys):
    rc = main(["bake", "rock.obj", "--tile", "--out", str(tmp_path), *TINY])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1
    assert "--tile" in err and "no input mesh" in err


@pytest.mark.parametrize("preset, why", [("glass-impact", "impact field radiates from one point"),
                                         ("wood-rings", "rings are centred on one point")])
def test_presets_whose_field_is_not_periodic_refuse(tmp_path, capsys, preset, why):
    rc = main(["bake", "--preset", preset, "--tile", "--out", str(tmp_path), *TINY])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1 and why in err, err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("setting, key, expected", [
    ("tile.triangles=300", "tile.triangles", "expected ≥ 463 for aspect 2:1"),
    ("tile.resolution=255", "tile.resolution", "expected an even width for aspect 2:1")])
def test_a_bad_wide_tile_names_the_field_that_is_wrong(tmp_path, capsys, setting, key,
                                                      expected):
    """A value that is wrong only together with ``aspect = "2:1"`` is blamed on itself,
    not on the aspect (which is fine, and the same value with it is what was asked)."""
    rc = main(["bake", "--preset", "mud", "--tile", "--out", str(tmp_path), "--set",
               "tile.aspect='2:1'", "--set", setting, "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and len(err.strip().splitlines()) == 1, err
    assert f"{key}: {expected}" in err and "tile.aspect" not in err, err
    assert not list(tmp_path.iterdir())


def test_an_image_that_does_not_tile_refuses(tmp_path, capsys):
    from baker.formats.images import write_image

    img = np.tile(np.linspace(0, 1, 32, dtype=np.float32), (32, 1))[..., None]
    write_image(tmp_path / "ramp.png", img, "png8", "linear")
    (tmp_path / "p.toml").write_text('extends = "image-stress"\n[[fields]]\ntype = "image"\n'
                                     'image = "ramp.png"\n')
    rc = main(["bake", "--preset", str(tmp_path / "p.toml"), "--tile", "--out",
               str(tmp_path / "o"), *TINY])
    err = capsys.readouterr().err
    assert rc == 2 and "ramp.png does not repeat without a seam" in err, err


def test_preview_of_a_tile_repeats_it_three_by_three(mud_tile, tmp_path):
    from baker.app.preview import TILE_REPEAT, load_scene, render_preview, repeat_tile

    scene = load_scene(Path(mud_tile["assets"]["glb"]))
    assert scene.extras["tile"] == {"period": [1.0, 1.0], "copies": 2}
    shown = repeat_tile(scene, TILE_REPEAT)
    assert np.isclose(shown.uv.max() - shown.uv.min(), 3.0)          # 3 × 3 tiles …
    assert np.allclose(np.ptp(shown.positions, axis=0), [3.0, 0.0, 3.0])  # … a tile each
    out = render_preview(mud_tile["assets"]["glb"], tmp_path / "p.png", size=64, views=1)
    img = read_image(out)[0]
    assert img.shape[:2] == (64, 64) and img.std() > 0.01


def test_preview_of_a_usd_tile_repeats_it_too_seen_from_above(mud_tile, tmp_path):
    """The USD material is recognised as a tile (the default prim's custom data), shown
    3 × 3 like the glTF sample — the same picture — and from high enough that the nine
    tiles fill the view rather than a band along the horizon."""
    from baker.app.preview import (BACKGROUND, TILE_ELEVATION_DEG, TILE_REPEAT, load_scene,
                                   render_preview, repeat_tile)
    from baker.app.preview.render import ELEVATION_DEG, render_views

    scene = load_scene(Path(mud_tile["assets"]["usda"]))
    assert scene.extras["tile"] == {"period": [1.0, 1.0], "copies": 2}
    a = read_image(render_preview(mud_tile["assets"]["usda"], tmp_path / "u.png", size=64,
                                  views=2))[0]
    b = read_image(render_preview(mud_tile["assets"]["glb"], tmp_path / "g.png", size=64,
                                  views=2))[0]
    assert np.percentile(np.abs(a - b), 99.9) <= 2.0 / 255.0

    def shown(elevation):  # fraction of the view the plane covers
        img = render_views(repeat_tile(scene, TILE_REPEAT), 64, 1, elevation)
        return (np.abs(img - np.asarray(BACKGROUND)).max(axis=2) > 1e-3).mean()

    assert shown(TILE_ELEVATION_DEG) > 0.3 > 2 * shown(ELEVATION_DEG)
