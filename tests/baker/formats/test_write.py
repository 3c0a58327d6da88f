"""Serialising a real bake (baker.formats.write): every format through its registered
writer, validated by the Khronos validator and UsdValidation and re-read by real readers;
the manifest lists every file once with its hash; same package, same bytes."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import egl_or_skip, mud_passes, shared_mesh

from baker.formats import write as write_mod
from baker.formats.gltf_read import read_gltf
from baker.formats.images import read_image, stored_values
from baker.formats.write import WRITERS, formats, register_writer, write_package
from baker.package.gather import gather

ALL = ("glb", "gltf", "usda", "usdc", "usdz")
needs_node = pytest.mark.skipif(shutil.which("node") is None, reason="Node.js is not on PATH")


def sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def test_manifest_lists_every_file_once_with_its_hash(tile_bake, tmp_path, monkeypatch):
    """Also with a relative output folder (the README's ``--out out``): every file once."""
    monkeypatch.chdir(tmp_path)
    w = write_package(gather(tile_bake), "out", ("glb", "gltf", "usda"), preset="mud", seed=4,
                      tool_version="9.9", extra={"profile": "khronos"})
    doc = json.loads(w.manifest.read_text())
    assert (doc["preset"], doc["seed"], doc["tool"], doc["tool_version"]) == ("mud", 4,
                                                                             "crackbake", "9.9")
    assert doc["formats"] == ["glb", "gltf", "usda"] and doc["profile"] == "khronos"
    paths = [e["path"] for e in doc["files"]]
    assert len(paths) == len(set(paths)), "a file is listed twice"
    on_disk = {p.name for p in (tmp_path / "out").iterdir()} - {w.manifest.name}
    assert set(paths) == on_disk
    for e in doc["files"]:
        p = tmp_path / "out" / e["path"]
        assert e["sha256"] == sha(p) and e["bytes"] == p.stat().st_size
    roles = {e["path"]: (e["role"], e["colorspace"]) for e in doc["files"]}
    assert roles["tile_BaseColor.png"] == ("base colour", "sRGB")
    assert roles["tile_Normal.png"] == ("normal", "raw")
    assert roles["tile_depth.png"] == ("crack depth", "raw")
    assert roles["tile.bin"] == ("gltf part", "n/a") and roles["tile.glb"] == ("glb asset", "n/a")


def test_written_textures_store_the_package_texels(tile_bake, tmp_path):
    pkg = gather(tile_bake, frames=2)
    write_package(pkg, tmp_path, ("glb",))
    for t in pkg.textures():
        back = read_image(tmp_path / t.file)[0]
        np.testing.assert_array_equal(back, stored_values(t.pixels, t.encoding), err_msg=t.file)


def test_same_package_same_bytes(tile_bake, tmp_path):
    pkg = gather(tile_bake)
    a = write_package(pkg, tmp_path / "a", ALL)
    b = write_package(gather(tile_bake), tmp_path / "b", ALL)
    assert [p.name for p, _, _ in a.files] == [p.name for p, _, _ in b.files]
    for (pa, _, _), (pb, _, _) in zip(a.files, b.files):
        assert sha(pa) == sha(pb), pa.name


def test_writers_are_chosen_by_suffix_from_the_registry(tile_bake, tmp_path, monkeypatch):
    assert formats() == ALL
    monkeypatch.setattr(write_mod, "WRITERS", dict(WRITERS))
    calls = []

    def stl(pkg, path):   # a format of one's own: one function and one registration
        calls.append(path.name)
        path.write_text(f"solid {pkg.name}\nendsolid\n")
        return [path]

    register_writer(".stl", stl)
    w = write_package(gather(tile_bake), tmp_path, ("stl", "glb"))
    assert calls == ["tile.stl"] and w.assets["stl"].read_text().startswith("solid tile")
    assert ("tile.stl" in {p.name for p, _, _ in w.files}) and w.assets["glb"].is_file()
    with pytest.raises(ValueError, match="formats: expected some of"):
        write_package(gather(tile_bake), tmp_path, ("fbx",))
    with pytest.raises(ValueError, match="suffix"):
        register_writer("obj", stl)


def test_a_failed_write_leaves_no_temporary_file(tile_bake, tmp_path, monkeypatch):
    def broken(pkg, path):
        raise OSError("disk full (simulated)")

    monkeypatch.setitem(WRITERS, ".usda", broken)
    with pytest.raises(OSError, match="disk full"):
        write_package(gather(tile_bake), tmp_path, ("usda",))
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]


@needs_node
def test_baked_asset_validates_and_reads_back_in_every_format(tile_bake, tmp_path):
    """A real bake as glb, gltf, usda, usdc and usdz: the Khronos validator reports no
    error and no warning, UsdValidation no error, and real readers see the mesh."""
    import trimesh
    from pxr import Usd, UsdGeom, UsdShade

    from baker.formats.gltf_validate import validate_gltf
    from baker.formats.usd_validate import validate_usd

    w = write_package(gather(tile_bake), tmp_path, ALL)
    n_tri = tile_bake.L.atlas_faces.shape[0]
    for fmt in ("glb", "gltf"):
        rep = validate_gltf(w.assets[fmt])
        assert rep.errors == 0 and rep.warnings == 0, rep.format()
    scene = trimesh.load(w.assets["glb"], force="scene")
    assert sum(g.faces.shape[0] for g in scene.geometry.values()
               if isinstance(g, trimesh.Trimesh)) == n_tri
    for fmt in ("usda", "usdc", "usdz"):
        rep = validate_usd(w.assets[fmt])
        assert not rep.errors, rep.errors
        stage = Usd.Stage.Open(str(w.assets[fmt]))
        mesh = next(UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
        assert len(mesh.GetFaceVertexCountsAttr().Get()) == n_tri
        assert UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()[0]


def test_kept_uv_round_trip_keeps_the_inputs_texture(tmp_path):
    """fuze.obj with its texture, UVs kept: the exported glTF's UVs are the input's and its
    base colour still shows the original texture outside the cracks."""
    fuze = shared_mesh("fuze.obj")
    egl_or_skip()
    from baker.pipeline.bake import bake
    from baker.pipeline.load import load_mesh
    from baker.pipeline.settings import BakeSettings

    mesh = load_mesh(fuze)
    s = BakeSettings(resolution=256, supersample=1, sim_triangles=4000, keep_uvs=True)
    res = bake(mesh, passes=mud_passes(), settings=s, seed=2)
    tex = read_image(mesh.base_color_texture)[0]
    w = write_package(gather(res, base_color_texture=tex), tmp_path, ("gltf",))
    g = read_gltf(w.assets["gltf"])
    prim = g.doc["meshes"][0]["primitives"][0]
    uv = g.accessor(prim["attributes"]["TEXCOORD_0"])
    np.testing.assert_array_equal(uv, mesh.uv.astype(np.float32))
    # outside the cracks the base colour is the original texture, resampled to 256²
    base = read_image(tmp_path / "fuze_BaseColor.png")[0][..., :3]
    ys = np.arange(256) * tex.shape[0] // 256
    xs = np.arange(256) * tex.shape[1] // 256
    ref = tex[ys][:, xs, :3]
    mask = res.maps["crack_mask"].texels[..., 0]
    clean = (mask < 0.01) & (res.coverage > 0.99)
    assert clean.mean() > 0.1
    assert np.abs(base[clean] - ref[clean]).max() < 2.5 / 255
    cracked = mask > 0.9
    if cracked.any():
        assert base[cracked].mean() < ref[cracked].mean()
