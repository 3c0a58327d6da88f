"""What the manifest says about the input, read back from the written files: where each
material's base colour came from (input texture, input factor, preset) and the unit
(``meters_per_unit``: ``--meters-per-unit``, else the preset's ``bake.meters_per_unit``
or the batch manifest's ``meters_per_unit``, else the file's)."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from baker.app.api import bake_asset, write_asset
from baker.app.batch import run_batch
from baker.app.batch_manifest import ManifestError, read_manifest
from baker.app.cli import main
from baker.app.preset_schema import PresetError
from baker.formats import images
from sim import primitives

pytestmark = pytest.mark.usefixtures("gl")
TINY = ["bake.resolution=64", "bake.sim_triangles=800", "bake.supersample=1",
        "bake.output_faces=200"]


def write_two_material_obj(folder):
    """An icosphere whose upper half uses ``red`` (Kd only) and lower half ``label``
    (Kd 1 1 1 and a blue map_Kd) — UVs by spherical projection."""
    pos, faces = primitives.icosphere(2)
    uv = np.column_stack([0.5 + np.arctan2(pos[:, 1], pos[:, 0]) / (2 * np.pi),
                          0.5 - np.arcsin(np.clip(pos[:, 2], -1, 1)) / np.pi])
    images.write_png8(folder / "label.png", np.tile([[[0.1, 0.2, 0.9]]], (8, 8, 1))
                      .astype(np.float32), "sRGB")
    (folder / "two.mtl").write_text("newmtl red\nKd 0.8 0.1 0.1\n\n"
                                    "newmtl label\nKd 1 1 1\nmap_Kd label.png\n")
    upper = pos[faces].mean(axis=1)[:, 2] > 0
    lines = ["mtllib two.mtl"] + [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in pos]
    lines += [f"vt {u:.6f} {1 - v:.6f}" for u, v in uv]
    for name, sel in (("red", upper), ("label", ~upper)):
        lines.append(f"usemtl {name}")
        lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces[sel] + 1]
    (folder / "two.obj").write_text("\n".join(lines) + "\n")
    return folder / "two.obj", int(upper.sum()), int((~upper).sum())


def manifest_of(baked, dest):
    return json.loads(write_asset(baked, dest).manifest.read_text())


def test_base_colour_source_per_material_in_the_manifest(tmp_path):
    obj, n_red, n_label = write_two_material_obj(tmp_path)
    baked = bake_asset(obj, "mud", overrides=TINY)
    sources = {e["material"]: e for e in manifest_of(baked, tmp_path / "a")["base_color"]}
    assert sources["red"] == {"material": "red", "faces": n_red, "source": "input factor"}
    assert sources["label"]["source"] == "input texture"
    assert sources["red"]["faces"] + sources["label"]["faces"] == n_red + n_label
    # and the colours say the same: the label's blue and the red factor are in the atlas
    base = baked.result.material.base_color[baked.result.material.has_color > 0]
    assert np.any(np.all(np.abs(base - [0.8, 0.1, 0.1]) < 0.02, axis=1))
    assert np.any((base[:, 2] > 0.5) & (base[:, 0] < 0.05))
    # the preset's colours on request: every material says so
    pre = bake_asset(obj, "mud", overrides=TINY + ["bake.preset_colors=true"])
    assert {e["source"] for e in manifest_of(pre, tmp_path / "b")["base_color"]} == {"preset"}
    # keeping the UVs ships the input's own texture
    kept = bake_asset(obj, "mud", overrides=TINY + ["bake.keep_uvs=true",
                                                    "bake.output_faces=1000000"])
    assert {e["source"] for e in manifest_of(kept, tmp_path / "c")["base_color"]} == \
        {"input texture"}


def test_an_input_without_material_and_the_builtin_asset_say_preset(tmp_path):
    pos, faces = primitives.icosphere(2)
    a = bake_asset((pos, faces), "mud", overrides=TINY)
    assert manifest_of(a, tmp_path / "a")["base_color"] == [
        {"material": None, "faces": faces.shape[0], "source": "preset"}]
    b = bake_asset(None, "mud", overrides=TINY)
    assert [e["source"] for e in manifest_of(b, tmp_path / "b")["base_color"]] == ["preset"]


def test_meters_per_unit_from_the_preset_key_the_argument_and_the_file(tmp_path):
    pos, faces = primitives.icosphere(2)
    trimesh.Trimesh(pos, faces).export(tmp_path / "ball.glb")      # glTF: metres
    plain = bake_asset(tmp_path / "ball.glb", "mud", overrides=TINY)
    assert manifest_of(plain, tmp_path / "a")["meters_per_unit"] == 1.0
    cm = bake_asset(tmp_path / "ball.glb", "mud", overrides=TINY + ["bake.meters_per_unit=0.01"])
    written = write_asset(cm, tmp_path / "b")
    assert json.loads(written.manifest.read_text())["meters_per_unit"] == 0.01
    scene = trimesh.load(written.assets["glb"])                    # the node scale: metres
    assert np.isclose(scene.extents.max() / np.ptp(plain.result.L.positions, axis=0).max(), 0.01,
                      rtol=1e-3)
    # the argument (--meters-per-unit) wins over the preset key
    arg = bake_asset(tmp_path / "ball.glb", "mud", overrides=TINY + ["bake.meters_per_unit=0.01"],
                     meters_per_unit=0.001)
    assert manifest_of(arg, tmp_path / "c")["meters_per_unit"] == 0.001
    with pytest.raises(PresetError, match="meters_per_unit"):
        bake_asset(tmp_path / "ball.glb", "mud", overrides=TINY + ["bake.meters_per_unit=-1"])
    # the CLI's --json says the same
    code = main(["bake", str(tmp_path / "ball.glb"), "--preset", "mud", "--out",
                 str(tmp_path / "cli"), "--json", "--quiet", "--meters-per-unit", "0.1",
                 *sum((["--set", s] for s in TINY), [])])
    assert code == 0
    m = json.loads((tmp_path / "cli" / "ball" / "ball_manifest.json").read_text())
    assert m["meters_per_unit"] == 0.1 and m["base_color"][0]["source"] == "preset"


def test_batch_manifest_meters_per_unit(tmp_path):
    pos, faces = primitives.icosphere(1)
    trimesh.Trimesh(pos, faces).export(tmp_path / "ball.stl")
    (tmp_path / "b.toml").write_text(
        'out = "out"\n[[asset]]\ninput = "ball.stl"\npresets = ["mud"]\n'
        f'set = {json.dumps(TINY)}\nmeters_per_unit = 0.001\n')
    report = run_batch(tmp_path / "b.toml", report=False)
    assert report.baked == 1 and report.failed == 0, report.entries
    m = json.loads((tmp_path / "out" / "mud" / "ball" / "ball_manifest.json").read_text())
    assert m["meters_per_unit"] == 0.001
    (tmp_path / "bad.toml").write_text('[[asset]]\ninput = "ball.stl"\npresets = ["mud"]\n'
                                       'meters_per_unit = "mm"\n')
    with pytest.raises(ManifestError, match=r"asset\[0\]\.meters_per_unit: expected a finite"):
        read_manifest(tmp_path / "bad.toml")
