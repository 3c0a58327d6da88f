"""The public Python API (baker.app.api): the README's example runs as written; a mesh path,
arrays or the built-in asset bake in memory; writing replaces the destination folder only
when complete."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from conftest import REPO

import baker
from baker.app.api import bake_asset, write_asset
from baker.formats import write as write_mod
from baker.pipeline.load import InputError
from sim import primitives

pytestmark = pytest.mark.usefixtures("gl")
TINY = ["bake.resolution=64", "bake.sim_triangles=1500", "bake.supersample=1"]


def readme_block(heading: str) -> str:
    text = (REPO / "README.md").read_text()
    section = text[text.index(f"## {heading}\n"):]
    return section.split("```python\n", 1)[1].split("```", 1)[0]


def write_plane_obj(path, cells=16):
    pos, faces = primitives.plane(cells, 1.0, 0.2, rng=0)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pos]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def test_the_readme_example_runs_as_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_plane_obj(tmp_path / "rock.obj")
    scope: dict = {}
    exec(readme_block("Python API"), scope)
    written = scope["written"]
    assert written.folder == tmp_path / "out" / "rock"
    assert written.assets["glb"] == written.folder / "SM_rock.glb"
    assert written.assets["glb"].is_file()
    assert written.manifest == written.folder / "rock_manifest.json"
    assert scope["baked"].result.maps["crack_mask"].texels.shape == (512, 512, 1)
    assert baker.bake_asset is bake_asset                       # `from baker import …`
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(".")]


def test_sources_arrays_path_and_builtin(tmp_path):
    pos, faces = primitives.plane(8, jitter=0.0)
    a = bake_asset((pos, faces), "mud", overrides=TINY)
    assert a.name == "mesh" and a.preset.name == "mud" and a.seed == 1
    write_plane_obj(tmp_path / "tile.obj", 8)
    b = bake_asset(tmp_path / "tile.obj", "mud", overrides=TINY, seed=2, name="t")
    assert b.name == "t" and b.result.settings.resolution == 64 and b.seed == 2
    c = bake_asset(None, "wood-grain", overrides=TINY)
    assert c.name == "wood-grain" and c.result.sim.crack_roots.shape[0] > 0
    with pytest.raises(InputError, match="missing.obj"):
        bake_asset(tmp_path / "missing.obj", "mud")
    with pytest.raises(TypeError, match="source"):
        bake_asset(42, "mud")


def snapshot(folder) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def test_write_replaces_the_folder_only_when_complete(tmp_path, monkeypatch):
    baked = bake_asset(None, "mud", overrides=TINY)
    dest = tmp_path / "mud"
    first = write_asset(baked, dest, formats=("glb",))
    before = snapshot(dest)
    assert first.folder == dest and "mud.glb" in before

    def broken(pkg, path):
        raise OSError("disk full (simulated)")

    # a late failure: another bake of the same asset (other seed, other bytes) fails in its
    # last writer, after the temporary folder holds its textures and its glb
    monkeypatch.setitem(write_mod.WRITERS, ".usda", broken)
    other = bake_asset(None, "mud", overrides=TINY, seed=2)
    with pytest.raises(OSError, match="disk full"):
        write_asset(other, dest, formats=("glb", "usda"))
    assert snapshot(dest) == before                            # the old folder, byte for byte
    assert [p.name for p in tmp_path.iterdir()] == ["mud"]     # no temporary folder left
    monkeypatch.undo()
    again = write_asset(baked, dest, formats=("glb", "usda"), frames=2)
    doc = json.loads(again.manifest.read_text())
    listed = {f["path"] for f in doc["files"]}
    assert {"mud.usda", "mud_frame_001.png", "mud_frame_002.png"} <= listed
    assert listed == set(os.listdir(dest)) - {"mud_manifest.json"}
    umask = os.umask(0)
    os.umask(umask)
    assert dest.stat().st_mode & 0o777 == 0o777 & ~umask, "not mkdtemp's 0700"
    assert np.array_equal(first.package.maps.normal.pixels, again.package.maps.normal.pixels)
