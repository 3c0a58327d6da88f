"""Serialising a real bake (baker.formats.write): every format through its registered
writer, validated by the Khronos validator and UsdValidation and re-read by real readers;
the manifest lists every file once with its hash; same package, same bytes."""

from __future__ import annotations

import hashlib
import json
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import (assert_colour_tags, egl_or_skip, mud_passes, normal_height_agreement,
                      shared_mesh)

from baker.formats import write as write_mod
from baker.formats.gltf_read import read_gltf
from baker.formats.images import read_image, stored_values
from baker.formats.write import WRITERS, formats, register_writer, write_package
from baker.package.gather import gather
from baker.package.profiles import PROFILES

ALL = ("glb", "gltf", "usda", "usdc", "usdz")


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


@pytest.mark.parametrize("profile", list(PROFILES))
def test_only_the_base_colour_png_is_tagged_srgb(tile_bake, tmp_path, profile):
    """docs/conventions.md, "colour spaces": in every profile and format, each shipped PNG —
    the files beside the asset, the GLB's embedded images, the usdz's packed ones — has
    sRGB/gAMA/cHRM chunks when it is the base colour and no colour chunk otherwise (the
    normal map, ORM, HDRP mask map, data maps and time-lapse frames are data)."""
    w = write_package(gather(tile_bake, profile=profile, frames=2), tmp_path, ALL)
    n_files = len(list(tmp_path.glob("*.png")))
    n_usdz = sum(n.endswith(".png") for n in zipfile.ZipFile(w.assets["usdz"]).namelist())
    assert n_files >= 11 and n_usdz >= 4
    assert assert_colour_tags(tmp_path) == n_files + 4 + n_usdz   # + the GLB's four slots


def corner_signs(pos, normals, tangents, signs, faces, uv) -> tuple[float, float]:
    """The smallest, over every face corner, of T · ∂P/∂a and (N × T)·sign · ∂P/∂b, both
    normalised, where (a, b) are the columns of ``uv`` (the reader's own convention)."""
    p, t = pos[faces].astype(np.float64), uv[faces].astype(np.float64)
    E = np.stack([p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]], axis=1)
    G = np.linalg.solve(np.stack([t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]], axis=1), E)
    G /= np.linalg.norm(G, axis=2, keepdims=True)
    T = tangents[faces].astype(np.float64)
    B = np.cross(normals[faces], T) * signs[faces][..., None]
    return (float(np.einsum("mkd,md->mk", T, G[:, 0]).min()),
            float(np.einsum("mkd,md->mk", B, G[:, 1]).min()))


def test_exported_tangent_frames_have_the_readers_sign(tile_bake, tmp_path):
    """docs/conventions.md, "tangent basis", as each reader sees the files: glTF's TANGENT
    points along +u and cross(NORMAL, TANGENT)·w along −v (image up, where a +Y green
    points); USD's primvars:tangents along +s and cross(normals, tangents)·tangentSigns
    along +t.  The tile is flat, so both are exact."""
    from pxr import Usd, UsdGeom

    w = write_package(gather(tile_bake), tmp_path, ("glb", "usda"))
    g = read_gltf(w.assets["glb"])
    a = g.doc["meshes"][0]["primitives"][0]["attributes"]
    tan = g.accessor(a["TANGENT"])
    uv = g.accessor(a["TEXCOORD_0"])
    faces = g.accessor(g.doc["meshes"][0]["primitives"][0]["indices"]).reshape(-1, 3)
    along_u, along_up = corner_signs(g.accessor(a["POSITION"]), g.accessor(a["NORMAL"]),
                                     tan[:, :3], tan[:, 3], faces, uv * [1, -1])
    assert along_u > 0.999 and along_up > 0.999, (along_u, along_up)

    stage = Usd.Stage.Open(str(w.assets["usda"]))
    mesh = next(UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
    pv = UsdGeom.PrimvarsAPI(mesh)
    along_s, along_t = corner_signs(
        np.array(mesh.GetPointsAttr().Get()), np.array(mesh.GetNormalsAttr().Get()),
        np.array(pv.GetPrimvar("tangents").Get()), np.array(pv.GetPrimvar("tangentSigns").Get()),
        np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3),
        np.array(pv.GetPrimvar("st").Get()))
    assert along_s > 0.999 and along_t > 0.999, (along_s, along_t)


@pytest.mark.parametrize("profile, green", [("khronos", 1), ("unreal", -1)])
def test_shipped_normal_map_green_has_the_profiles_absolute_sign(tile_bake, tmp_path,
                                                                 profile, green):
    """The normal PNG a profile ships tilts with the shipped height map's slopes: +Y green
    (OpenGL, khronos) correlates with the slope up the image, −Y (DirectX, unreal) against
    it; red follows +u in both."""
    pkg = gather(tile_bake, profile=profile)
    write_package(pkg, tmp_path, ("glb",))
    normal = read_image(tmp_path / pkg.maps.normal.file)[0]
    height = read_image(tmp_path / pkg.maps.height.file)[0][..., 0]     # offset + x·scale
    assert pkg.maps.height_scale > 0
    r_x, r_y = normal_height_agreement(normal, height, tile_bake.coverage > 0.999)
    assert r_x > 0.3 and green * r_y > 0.3, (r_x, r_y)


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


@pytest.mark.usefixtures("gltf_validator")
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


def textured_tile(folder: Path) -> Path:
    """An OBJ tile (12 × 12 cells, jittered) with its own UVs, an MTL and a colour texture:
    kept-UV coverage that needs nothing outside the repository."""
    from baker.formats.images import write_png8
    from sim import primitives

    pos, faces = primitives.plane(12, rng=3)
    y, x = np.mgrid[0:64, 0:64] / 63.0
    write_png8(folder / "tile texture.png", np.stack([x, y, 0.5 + 0 * x], axis=2), "sRGB")
    (folder / "tile.mtl").write_text("newmtl rock\nKd 1 1 1\nmap_Kd tile texture.png\n")
    lines = ["mtllib tile.mtl", "usemtl rock"]
    lines += [f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in pos]
    lines += [f"vt {a + 0.5:.6f} {b + 0.5:.6f}" for a, b, _ in pos]       # OBJ: v up
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in faces + 1]
    (folder / "tile.obj").write_text("\n".join(lines) + "\n")
    return folder / "tile.obj"


@pytest.mark.parametrize("source", ["textured tile", "fuze.obj"])
def test_kept_uv_round_trip_keeps_the_inputs_texture(tmp_path, source):
    """A textured input with its UVs kept (a tile made here; fuze.obj from
    ../shared/meshes): the exported glTF's UVs are the input's and its base colour still
    shows the original texture outside the cracks, darker in them."""
    path = textured_tile(tmp_path) if source == "textured tile" else shared_mesh(source)
    egl_or_skip()
    from baker.pipeline.bake import bake
    from baker.pipeline.load import load_mesh
    from baker.pipeline.settings import BakeSettings

    mesh = load_mesh(path)
    assert mesh.uv is not None and mesh.base_color_texture is not None
    s = BakeSettings(resolution=256, supersample=1, sim_triangles=4000, keep_uvs=True)
    res = bake(mesh, passes=mud_passes(), settings=s, seed=2)
    tex = read_image(mesh.base_color_texture)[0]
    w = write_package(gather(res, base_color_texture=tex), tmp_path / "out", ("gltf",))
    g = read_gltf(w.assets["gltf"])
    prim = g.doc["meshes"][0]["primitives"][0]
    uv = g.accessor(prim["attributes"]["TEXCOORD_0"])
    np.testing.assert_array_equal(uv, mesh.uv.astype(np.float32))
    # outside the cracks the base colour is the original texture, resampled to 256²
    base = read_image(w.assets["gltf"].parent / f"{mesh.name}_BaseColor.png")[0][..., :3]
    ys = np.arange(256) * tex.shape[0] // 256
    xs = np.arange(256) * tex.shape[1] // 256
    ref = tex[ys][:, xs, :3]
    mask = res.maps["crack_mask"].texels[..., 0]
    clean = (mask < 0.01) & (res.coverage > 0.99)
    assert clean.mean() > 0.1
    assert np.abs(base[clean] - ref[clean]).max() < 2.5 / 255
    cracked = mask > 0.9
    assert cracked.sum() > 100, "the kept-UV bake did not crack"
    assert base[cracked].mean() < ref[cracked].mean()
