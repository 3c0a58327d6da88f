"""Packaging a bake: profiles, base colour / ORM, cracks.json and manifest.json."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest
from baker.pipeline.bake import BakeSettings, bake
from baker.pipeline.load import load_mesh_arrays
from baker.formats.images import read_image
from conftest import egl_or_skip, shared_mesh

from baker.export import export_asset
from sim import SimParams, UniformShrinkage, primitives

MUD = [(SimParams(), [UniformShrinkage(1.0, jitter=0.05)])]


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    egl_or_skip()
    pos, faces = primitives.plane(8, jitter=0.0)  # an open tile: free boundaries
    out = tmp_path_factory.mktemp("tile")
    s = BakeSettings(resolution=128, supersample=2, sim_triangles=3000, output_faces=None)
    return bake(load_mesh_arrays(pos, faces, name="tile"), out, passes=MUD, settings=s, seed=4)


def test_manifest_lists_every_file_with_its_hash(baked, tmp_path):
    ex = export_asset(baked, tmp_path, formats=("glb", "usda"), preset="mud", seed=4)
    doc = json.loads(ex.manifest.read_text())
    assert doc["preset"] == "mud" and doc["seed"] == 4 and doc["tool"] == "crackbake"
    listed = {e["path"]: e for e in doc["files"]}
    for p, role, cs in ex.files:
        e = listed[str(Path(p).relative_to(tmp_path)) if Path(p).is_relative_to(tmp_path)
                   else str(p)]
        assert e["sha256"] == hashlib.sha256(Path(p).read_bytes()).hexdigest()
        assert e["bytes"] == Path(p).stat().st_size
    roles = {e["role"]: e["colorspace"] for e in doc["files"]}
    assert roles["base colour"] == "sRGB" and roles["normal"] == "raw"
    assert ex.assets["glb"].exists() and ex.assets["usda"].exists()


def test_cracks_json_graph(baked, tmp_path):
    ex = export_asset(baked, tmp_path, formats=("glb",))
    doc = json.loads(ex.cracks.read_text())
    res = baked.sim
    assert len(doc["edges"]) == res.crack_roots.shape[0] > 0
    V = np.array([v["position"] for v in doc["vertices"]])
    assert np.abs(V[:, 2]).max() < 1e-6, "crack points must lie on the output surface"
    for e in doc["edges"]:
        assert 0 <= e["birth_time"] <= 1 and e["birth_event"] >= 1 and e["opening"] >= 0
        assert all(0 <= i < len(V) for i in e["vertices"])
    kinds = {v["boundary"] for v in doc["vertices"]}
    assert "free" in kinds, "cracks of an open tile reach its free boundary"
    on_edge = [v for v in doc["vertices"] if v["boundary"] == "free"]
    assert all(max(abs(v["position"][0]), abs(v["position"][1])) > 0.5 - 1e-6 for v in on_edge)


def test_profiles_name_files_and_flip_normals(baked, tmp_path):
    k = export_asset(baked, tmp_path / "k", formats=("glb",))
    u = export_asset(baked, tmp_path / "u", formats=("glb",), profile="unreal")
    names = {Path(p).name for p, _, _ in u.files}
    assert {"T_tile_D.png", "T_tile_N.png", "T_tile_ORM.png"} <= names
    gl = read_image(tmp_path / "k" / "tile_Normal.png")[0]
    dx = read_image(tmp_path / "u" / "T_tile_N.png")[0]
    np.testing.assert_allclose(dx[..., 1], 1.0 - gl[..., 1], atol=1 / 255 + 1e-6)
    np.testing.assert_array_equal(dx[..., [0, 2]], gl[..., [0, 2]])
    uni = export_asset(baked, tmp_path / "y", formats=("glb",), profile="unity")
    mm = read_image(tmp_path / "y" / "tile_MaskMap.png")[0]
    orm = read_image(tmp_path / "y" / "tile_OcclusionRoughnessMetallic.png")[0]
    assert mm.shape[2] == 4
    np.testing.assert_allclose(mm[..., 1], orm[..., 0], atol=1 / 255 + 1e-6)  # G = AO
    np.testing.assert_allclose(mm[..., 3], 1 - orm[..., 1], atol=1 / 255 + 1e-6)  # A = smooth
    assert uni.assets["glb"].exists() and k.assets["glb"].exists()
    with pytest.raises(ValueError, match="profile"):
        export_asset(baked, tmp_path / "z", profile="cryengine")


def test_base_color_darkens_in_cracks(baked, tmp_path):
    export_asset(baked, tmp_path, formats=("glb",))
    base = read_image(tmp_path / "tile_BaseColor.png")[0]
    mask = read_image(baked.files["crack_mask"])[0][..., 0]
    lum = base[..., :3].mean(axis=2)
    assert lum[mask > 0.9].mean() < 0.6 * lum[mask < 0.05].mean()


def test_baked_asset_validates_in_every_format(baked, tmp_path):
    """A real bake exported as glb, gltf, usda, usdc and usdz: the Khronos validator reports
    no error and no warning, UsdValidation no error, and real readers see the mesh."""
    from baker.formats.gltf_validate import validate_gltf
    from baker.formats.usd_validate import validate_usd

    ex = export_asset(baked, tmp_path, formats=("glb", "gltf", "usda", "usdc", "usdz"))
    n_tri = baked.L.atlas_faces.shape[0]
    for fmt in ("glb", "gltf"):
        rep = validate_gltf(ex.assets[fmt])
        assert rep.errors == 0 and rep.warnings == 0, rep.format()
    import trimesh

    scene = trimesh.load(ex.assets["glb"], force="scene")
    tris = sum(g.faces.shape[0] for g in scene.geometry.values()
               if isinstance(g, trimesh.Trimesh))
    assert tris == n_tri
    from pxr import Usd, UsdGeom, UsdShade

    for fmt in ("usda", "usdc", "usdz"):
        rep = validate_usd(ex.assets[fmt])
        assert not rep.errors, rep.errors
        stage = Usd.Stage.Open(str(ex.assets[fmt]))
        mesh = next(UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh))
        assert len(mesh.GetFaceVertexCountsAttr().Get()) == n_tri
        mat, _ = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()
        assert mat


def test_kept_uv_round_trip_keeps_the_inputs_texture(tmp_path):
    """fuze.obj with its texture, UVs kept: the exported glTF's UVs are the input's and its
    base colour still shows the original texture outside the cracks."""
    fuze = shared_mesh("fuze.obj")
    egl_or_skip()
    from baker.pipeline.load import load_mesh

    mesh = load_mesh(fuze)
    s = BakeSettings(resolution=256, supersample=1, sim_triangles=4000, keep_uvs=True)
    res = bake(mesh, tmp_path / "bake", passes=MUD, settings=s, seed=2)
    ex = export_asset(res, tmp_path / "out", formats=("gltf",),
                      base_color_texture=mesh.base_color_texture)
    doc = json.loads(ex.assets["gltf"].read_text())
    prim = doc["meshes"][0]["primitives"][0]
    acc = doc["accessors"][prim["attributes"]["TEXCOORD_0"]]
    view = doc["bufferViews"][acc["bufferView"]]
    buf = (tmp_path / "out" / doc["buffers"][view["buffer"]]["uri"]).read_bytes()
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    uv = np.frombuffer(buf, np.float32, count=2 * acc["count"], offset=start).reshape(-1, 2)
    np.testing.assert_allclose(uv, mesh.uv.astype(np.float32), atol=0)
    # outside the cracks the base colour is the original texture, resampled to 256²
    base = read_image(tmp_path / "out" / "fuze_BaseColor.png")[0][..., :3]
    tex = read_image(mesh.base_color_texture)[0][..., :3]
    ys = np.arange(256) * tex.shape[0] // 256
    xs = np.arange(256) * tex.shape[1] // 256
    ref = tex[ys][:, xs]
    mask = read_image(res.files["crack_mask"])[0][..., 0]
    clean = (mask < 0.01) & (res.coverage > 0.99)
    assert clean.mean() > 0.1
    assert np.abs(base[clean] - ref[clean]).max() < 2.5 / 255
    cracked = mask > 0.9
    if cracked.any():
        assert base[cracked].mean() < ref[cracked].mean()
