"""Batch manifests ask for tileable materials with ``tile = true`` (baker.app.batch)."""

from __future__ import annotations

import json

import pytest

from baker.app.batch import ManifestError, run_batch

pytestmark = pytest.mark.usefixtures("gl")


def test_a_manifest_bakes_tiles_and_refuses_the_presets_that_do_not_tile(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text('out = "o"\nformats = ["glb"]\n[[asset]]\npresets = ["mud", "wood-rings"]\n'
                 'tile = true\nset = ["tile.resolution=64", "tile.triangles=800"]\n')
    rep = run_batch(m, quiet=True)
    assert rep.baked == 1 and rep.failed == 1
    bad = [e for e in rep.entries if e.get("error")]
    assert "rings are centred on one point" in bad[0]["error"]
    cracks = json.loads((tmp_path / "o" / "mud" / "mud" / "mud_cracks.json").read_text())
    assert cracks["period"] == [1.0, 1.0]
    # a re-run skips the finished tile
    assert run_batch(m, quiet=True).skipped == 1


def test_tile_takes_no_input_and_is_a_boolean(tmp_path):
    m = tmp_path / "m.toml"
    m.write_text('[[asset]]\ninput = "x.obj"\npresets = ["mud"]\ntile = true\n')
    with pytest.raises(ManifestError, match=r"asset\[0\]\.tile: expected no input mesh"):
        run_batch(m)
    m.write_text('[[asset]]\npresets = ["mud"]\ntile = "yes"\n')
    with pytest.raises(ManifestError, match=r"asset\[0\]\.tile: expected true or false"):
        run_batch(m)
