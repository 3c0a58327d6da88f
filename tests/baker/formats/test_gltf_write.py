"""The glTF writer: Khronos validator (0 errors, 0 warnings), trimesh round trip, the JSON
it writes, byte determinism, data maps in extras, and the package checks (written once,
in baker.package.asset) that refuse what glTF cannot hold."""

from __future__ import annotations

import dataclasses
import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
import trimesh

from baker.formats import gltf_validate as vg
from baker.formats.gltf_write import write_gltf
from baker.formats.images import decode_image, read_image, stored_values
from baker.formats.write import write_textures
from baker.package.asset import AssetPackage, CrackGraph, MaterialMaps, Texture
from baker.pipeline.tangents import tangent_frames

# every validator test asks for the `gltf_validator` fixture (conftest: skips without Node
# and npm, fails under CRACKBAKE_REQUIRE_ALL)
#: float32 rounding of values in [0, 1] (TEXCOORD_0 is stored as float32)
F32_ATOL = 1e-7
TEX = 32                                   # texture size (texels)


# --------------------------------------------------------------------------- fixtures

def grid_patch(n: int, x0: float, mirrored: bool):
    """A wavy (n × n)-cell height-field patch over [x0, x0 + 1] × [0, 1] in xz, UV-mapped
    onto half of the atlas; ``mirrored`` flips u, not the winding (handedness w = −1)."""
    s = np.linspace(0.0, 1.0, n + 1)
    X, Z = np.meshgrid(s, s)
    x, z = X.ravel(), Z.ravel()
    pos = np.column_stack([x + x0, 0.1 * np.sin(3.0 * x) * np.cos(2.0 * z), z])
    u = 0.5 * (1.0 - x) if mirrored else 0.5 * x
    uv = np.column_stack([u + (0.5 if mirrored else 0.0), z])
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    faces = np.concatenate([np.column_stack([a, d, c]), np.column_stack([a, c, b])])
    return pos, faces, uv


def tex(file: str, pixels, encoding: str = "png8", colorspace: str = "linear",
        role: str = "test") -> Texture:
    px = np.asarray(pixels, np.float32)
    return Texture(file, px[..., None] if px.ndim == 2 else px, encoding, colorspace, role)


def make_package(*, name: str = "slab", **overrides) -> AssetPackage:
    """Two UV islands (one mirrored), MikkTSpace-style tangents, three material textures,
    a height map and three data maps (in memory), and five crack segments."""
    p0, f0, uv0 = grid_patch(6, 0.0, False)
    p1, f1, uv1 = grid_patch(6, 1.0, True)
    pos = np.concatenate([p0, p1])
    faces = np.concatenate([f0, f1 + len(p0)]).astype(np.int64)
    uv = np.concatenate([uv0, uv1])
    frames = tangent_frames(pos, faces, uv)
    rng = np.random.default_rng(7)
    maps = MaterialMaps(
        base_color=tex(f"{name}_BaseColor.png", rng.random((TEX, TEX, 3)), colorspace="sRGB"),
        normal=tex(f"{name}_Normal.png", np.tile([0.5, 0.5, 1.0], (TEX, TEX, 1))),
        orm=tex(f"{name}_OcclusionRoughnessMetallic.png", rng.random((TEX, TEX, 3))),
        height=tex(f"{name}_height.png", rng.random((TEX, TEX)), "png16"),
        height_scale=0.02, height_offset=-0.01)
    data = {"crack_mask": tex(f"{name}_crack_mask.png", rng.random((TEX, TEX))),
            "cell_id": tex(f"{name}_cell_id.png", rng.random((TEX, TEX)), "png16"),
            "depth": tex(f"{name}_depth.exr", rng.random((TEX, TEX)), "exr")}
    pick = [3, 10, 17, 24, 60, 61, 62]
    edges = np.array([[0, 1], [1, 2], [2, 3], [4, 5], [5, 6]], np.int64)
    cracks = CrackGraph(pos[pick], uv[pick], edges, np.array([""] * 7), np.arange(1, 6),
                        np.linspace(0.2, 1.0, 5), np.zeros(5, np.int64), np.full(5, 0.01), 5)
    kw = dict(name=name, file_stem=name, positions=pos, normals=frames.normals,
              tangents=frames.tangents, uv=uv, faces=faces, maps=maps, data_maps=data,
              cracks=cracks, extras={"preset": "mud", "seed": 1})
    kw.update(overrides)
    return AssetPackage(**kw)


def write(pkg: AssetPackage, path: Path) -> list[Path]:
    """The textures, then the asset (what baker.formats.write.write_package does)."""
    write_textures(pkg, path.parent)
    return write_gltf(pkg, path)


def read_document(path: Path) -> tuple[dict, bytes]:
    """(glTF JSON, buffer 0 bytes) of a .glb or .gltf, parsed by hand (glTF 2.0 §4.4)."""
    raw = path.read_bytes()
    if path.suffix == ".glb":
        magic, version, length = struct.unpack_from("<III", raw, 0)
        assert (magic, version, length) == (0x46546C67, 2, len(raw))
        n, kind = struct.unpack_from("<II", raw, 12)
        assert kind == 0x4E4F534A and n % 4 == 0
        doc = json.loads(raw[20:20 + n])
        m, kind = struct.unpack_from("<II", raw, 20 + n)
        assert kind == 0x004E4942 and m % 4 == 0 and 28 + n + m == len(raw)
        return doc, raw[28 + n:28 + n + m]
    doc = json.loads(raw)
    return doc, (path.parent / doc["buffers"][0]["uri"]).read_bytes()


def accessor_array(doc: dict, buf: bytes, index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = {5126: "<f4", 5125: "<u4", 5123: "<u2"}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    a = np.frombuffer(buf, dtype, acc["count"] * width, view["byteOffset"])
    return a.reshape(acc["count"], width)


def image_bytes(doc: dict, buf: bytes, path: Path, image: int) -> bytes:
    img = doc["images"][image]
    if "bufferView" in img:
        v = doc["bufferViews"][img["bufferView"]]
        return buf[v["byteOffset"]:v["byteOffset"] + v["byteLength"]]
    return (path.parent / img["uri"]).read_bytes()


def assert_valid(path: Path) -> vg.GltfReport:
    report = vg.validate_gltf(path)
    assert report.errors == 0 and report.warnings == 0, report.format()
    return report


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The test package written as .glb and .gltf (inputs in a separate folder)."""
    root = tmp_path_factory.mktemp("gltf")
    pkg = make_package()
    files = {ext: write(pkg, root / ext / f"slab.{ext}") for ext in ("glb", "gltf")}
    return pkg, files


EXTS = ("glb", "gltf")


# --------------------------------------------------------------------------- validator

@pytest.mark.usefixtures("gltf_validator")
@pytest.mark.parametrize("ext", EXTS)
def test_khronos_validator_reports_no_error_and_no_warning(exported, ext):
    pkg, files = exported
    report = assert_valid(files[ext][0])
    # the only expected message: the crack lines' TEXCOORD_0, used by no material
    assert {m.code for m in report.messages} <= {"UNUSED_OBJECT"}, report.format()
    assert report.info["totalTriangleCount"] == len(pkg.faces)
    images = [r for r in report.info["resources"] if r["pointer"].startswith("/images/")]
    assert len(images) == 3 and all(r["image"]["bits"] == 8 for r in images)


@pytest.mark.usefixtures("gltf_validator")
def test_validator_reports_errors_of_a_broken_file(exported, tmp_path):
    """The harness is not a no-op: a wrong POSITION max is an error it reports."""
    _, files = exported
    for f in files["gltf"]:
        shutil.copy(f, tmp_path / f.name)
    broken = tmp_path / "slab.gltf"
    doc = json.loads(broken.read_text())
    doc["accessors"][doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]["max"][0] += 1
    broken.write_text(json.dumps(doc))
    report = vg.validate_gltf(broken)
    assert report.errors >= 1
    assert "ACCESSOR_MAX_MISMATCH" in {m.code for m in report.messages}, report.format()


# --------------------------------------------------------------------------- round trip

@pytest.mark.parametrize("ext", EXTS)
def test_trimesh_reads_the_mesh_material_and_uv(exported, ext):
    pkg, files = exported
    path = files[ext][0]
    scene = trimesh.load(path, force="scene")
    mesh = scene.geometry[pkg.name]
    assert isinstance(mesh, trimesh.Trimesh)
    assert len(mesh.faces) == len(pkg.faces)
    material = mesh.visual.material
    assert isinstance(material, trimesh.visual.material.PBRMaterial)
    # trimesh flips v on import (its UV origin is bottom-left); compare per face corner,
    # which does not depend on how trimesh merges or orders vertices
    np.testing.assert_allclose(mesh.visual.uv[mesh.faces],
                               np.column_stack([pkg.uv[:, 0], 1.0 - pkg.uv[:, 1]])[pkg.faces],
                               rtol=0, atol=F32_ATOL)
    np.testing.assert_allclose(mesh.vertices[mesh.faces], pkg.positions[pkg.faces],
                               rtol=0, atol=1e-6)
    # every material slot resolves to its texture: the image it names holds the shipped
    # file's bytes and decodes (OpenImageIO; trimesh would need Pillow, not a dependency)
    # to the package's texels
    doc, buf = read_document(path)
    mat = doc["materials"][0]
    slots = {"baseColorTexture": pkg.maps.base_color, "normalTexture": pkg.maps.normal,
             "occlusionTexture": pkg.maps.orm,
             "metallicRoughnessTexture": pkg.maps.orm}
    for slot, t in slots.items():
        ref = mat["pbrMetallicRoughness"].get(slot) or mat[slot]
        data = image_bytes(doc, buf, path, doc["textures"][ref["index"]]["source"])
        assert data == (path.parent / t.file).read_bytes(), slot
        np.testing.assert_array_equal(decode_image(data, t.file),
                                      stored_values(t.pixels, t.encoding), err_msg=slot)


@pytest.mark.parametrize("ext", EXTS)
def test_json_content(exported, ext):
    pkg, files = exported
    doc, buf = read_document(files[ext][0])
    assert doc["asset"] == {"generator": "crackbake", "version": "2.0"}
    prim = doc["meshes"][0]["primitives"][0]
    assert prim["mode"] == 4 and set(prim["attributes"]) == {"POSITION", "NORMAL", "TANGENT",
                                                             "TEXCOORD_0"}
    tan = doc["accessors"][prim["attributes"]["TANGENT"]]
    assert (tan["componentType"], tan["type"]) == (5126, "VEC4")
    np.testing.assert_allclose(accessor_array(doc, buf, prim["attributes"]["TANGENT"]),
                               pkg.tangents, atol=1e-6)
    assert set(np.unique(pkg.tangents[:, 3])) == {-1.0, 1.0}    # both handednesses tested
    np.testing.assert_allclose(accessor_array(doc, buf, prim["attributes"]["TEXCOORD_0"]),
                               pkg.uv, rtol=0, atol=F32_ATOL)
    pos = doc["accessors"][prim["attributes"]["POSITION"]]
    np.testing.assert_array_equal(pos["min"], pkg.positions.astype(np.float32).min(axis=0))
    np.testing.assert_array_equal(pos["max"], pkg.positions.astype(np.float32).max(axis=0))
    ind = doc["accessors"][prim["indices"]]
    assert ind["componentType"] == 5123                         # 98 vertices fit uint16
    np.testing.assert_array_equal(accessor_array(doc, buf, prim["indices"]).reshape(-1, 3),
                                  pkg.faces)
    for view in doc["bufferViews"]:
        assert view["byteOffset"] % 4 == 0
    # material: ORM image shared by occlusion and metallic-roughness, explicit factors
    mat = doc["materials"][prim["material"]]
    pbr = mat["pbrMetallicRoughness"]
    assert pbr["metallicFactor"] == 1 and pbr["roughnessFactor"] == 1
    assert pbr["metallicRoughnessTexture"]["index"] == mat["occlusionTexture"]["index"]
    assert len(doc["images"]) == 3 and len(doc["textures"]) == 3
    assert doc["samplers"] == [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497,
                                "wrapT": 10497}]
    assert all(t["sampler"] == 0 for t in doc["textures"])


@pytest.mark.parametrize("ext", EXTS)
def test_crack_lines_primitive(exported, ext):
    pkg, files = exported
    doc, buf = read_document(files[ext][0])
    names = [m["name"] for m in doc["meshes"]]
    assert names == [pkg.name, f"{pkg.name}_cracks"]
    assert [n["name"] for n in doc["nodes"]] == names
    lines = doc["meshes"][1]["primitives"][0]
    assert lines["mode"] == 1 and "material" not in lines
    assert set(lines["attributes"]) == {"POSITION", "TEXCOORD_0"}
    ind = doc["accessors"][lines["indices"]]
    assert ind["componentType"] == 5125 and ind["count"] == 2 * len(pkg.cracks.edges)
    np.testing.assert_array_equal(accessor_array(doc, buf, lines["indices"]).reshape(-1, 2),
                                  pkg.cracks.edges)
    np.testing.assert_allclose(accessor_array(doc, buf, lines["attributes"]["TEXCOORD_0"]),
                               pkg.cracks.uv, rtol=0, atol=F32_ATOL)
    path3d = trimesh.load(files[ext][0], force="scene").geometry[f"{pkg.name}_cracks"]
    # trimesh 5.2 reads a LINES primitive as one polyline through all its vertices (it
    # ignores the indices), so only the vertices are comparable there
    assert isinstance(path3d, trimesh.path.Path3D)
    np.testing.assert_allclose(path3d.vertices, pkg.cracks.points, rtol=0, atol=1e-6)


@pytest.mark.parametrize("ext", EXTS)
def test_data_maps_listed_in_extras_and_shipped(exported, ext):
    pkg, files = exported
    path = files[ext][0]
    doc, _ = read_document(path)
    cb = doc["extras"]["crackbake"]
    assert list(cb["data_maps"]) == list(pkg.data_maps)
    for name, uri in cb["data_maps"].items():
        shipped = path.parent / uri
        assert shipped.is_file() and shipped in files[ext]
        t = pkg.data_maps[name]
        np.testing.assert_array_equal(read_image(shipped)[0], stored_values(t.pixels, t.encoding))
    assert cb["height"] == {"uri": pkg.maps.height.file, "scale": 0.02, "offset": -0.01}
    assert (path.parent / cb["height"]["uri"]).is_file()
    assert cb["normal_green_down"] is False
    assert cb["preset"] == "mud" and cb["seed"] == 1
    # no data map is a glTF image
    uris = {i.get("uri") for i in doc["images"]}
    assert not uris & set(cb["data_maps"].values())
    assert all(f.is_file() for f in files[ext])


def test_written_file_lists(exported):
    pkg, files = exported
    glb, gltf = files["glb"], files["gltf"]
    shipped = 3 + 1 + len(pkg.data_maps)          # material, height, data maps
    assert glb[0].suffix == ".glb" and len(glb) == 1 + shipped
    assert gltf[0].suffix == ".gltf" and gltf[1] == gltf[0].with_suffix(".bin")
    assert len(gltf) == 2 + shipped and len(set(gltf)) == len(gltf)
    for listed in (glb, gltf):
        assert sorted(p.name for p in listed[0].parent.iterdir()) == sorted(p.name for p in listed)


@pytest.mark.parametrize("ext", EXTS)
def test_bytes_are_deterministic(tmp_path, ext):
    pkg = make_package()
    a = write(pkg, tmp_path / "a" / f"slab.{ext}")
    b = write(pkg, tmp_path / "b" / f"slab.{ext}")
    again = write(pkg, tmp_path / "a" / f"slab.{ext}")
    assert [p.name for p in a] == [p.name for p in b] == [p.name for p in again]
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes(), x.name
    assert not list((tmp_path / "a").glob(".*.tmp"))


# --------------------------------------------------------------------------- options

def directx_z_up_package() -> AssetPackage:
    """The test package with a DirectX normal map, Z up, in centimetres, no height map."""
    pkg = make_package()
    maps = MaterialMaps(pkg.maps.base_color, pkg.maps.normal, pkg.maps.orm,
                        normal_green_down=True)
    return dataclasses.replace(pkg, maps=maps, up_axis="Z", meters_per_unit=0.01)


def test_directx_normals_z_up_and_units_are_recorded(tmp_path):
    pkg = directx_z_up_package()
    path = write(pkg, tmp_path / "out" / "slab.glb")[0]
    doc, _ = read_document(path)
    assert doc["extras"]["crackbake"]["normal_green_down"] is True
    assert doc["materials"][0]["normalTexture"]["extras"] == {
        "crackbake": {"normal_green_down": True}}
    assert "height" not in doc["extras"]["crackbake"]
    for node in doc["nodes"]:
        assert node["scale"] == [0.01] * 3
        np.testing.assert_allclose(node["rotation"], [-np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    scene = trimesh.load(path, force="scene")
    world = scene.graph.get(pkg.name)[0]
    placed = trimesh.transform_points(pkg.positions, world)
    # Z-up (x, y, z) → Y-up (x, z, −y), centimetres → metres
    np.testing.assert_allclose(placed, 0.01 * pkg.positions[:, [0, 2, 1]] * [1, 1, -1],
                               atol=1e-9)


def big_package(k: int) -> AssetPackage:
    """The test package without data maps and cracks, padded to ``k`` vertices, one face
    using the last one."""
    base = make_package(data_maps={}, cracks=CrackGraph())

    def pad(a):
        return np.concatenate([a, np.repeat(a[-1:], k - len(a), axis=0)])

    faces = np.concatenate([base.faces, [[0, k - 1, 1]]])
    return dataclasses.replace(base, positions=pad(base.positions), normals=pad(base.normals),
                               tangents=pad(base.tangents), uv=pad(base.uv), faces=faces)


def test_uint32_indices_above_uint16_range(tmp_path):
    """65 535 vertices still fit uint16 (max index 65 534, below the restart value);
    65 536 need uint32."""
    for k, expect in ((65535, 5123), (65536, 5125)):
        path = write(big_package(k), tmp_path / f"k{k}" / "big.glb")[0]
        doc, buf = read_document(path)
        prim = doc["meshes"][0]["primitives"][0]
        assert len(doc["meshes"]) == 1
        assert doc["accessors"][prim["indices"]]["componentType"] == expect
        assert accessor_array(doc, buf, prim["indices"]).max() == k - 1


@pytest.mark.usefixtures("gltf_validator")
@pytest.mark.parametrize("variant", ["directx-z-up", "uint32"])
def test_option_variants_validate(tmp_path, variant):
    """The Khronos validator accepts the DirectX / Z-up / centimetre variant and a uint32
    index buffer (the checks of their content above run without the validator)."""
    pkg = directx_z_up_package() if variant == "directx-z-up" else big_package(65536)
    assert_valid(write(pkg, tmp_path / "out" / "slab.glb")[0])


def test_textures_must_be_written_first(tmp_path):
    pkg = make_package()
    with pytest.raises(FileNotFoundError, match="slab_BaseColor.png"):
        write_gltf(pkg, tmp_path / "slab.glb")
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- refusals

def test_16_bit_base_color_is_refused_naming_the_file():
    deep = tex("deep_BaseColor.png", np.full((8, 8, 3), 0.5), "png16", "sRGB")
    maps = dataclasses.replace(make_package().maps, base_color=deep)
    with pytest.raises(ValueError, match="maps.base_color.*8-bit PNG.*png16"):
        make_package(maps=maps)


@pytest.mark.parametrize("args, match", [
    (("a.exr", np.zeros((4, 4, 1)), "png8", "raw", "x"), "suffix"),
    (("a.png", np.zeros((4, 4, 5)), "png8", "raw", "x"), "1 ≤ C ≤ 4"),
    (("a.png", np.full((4, 4, 1), np.nan), "png8", "raw", "x"), "finite"),
    (("sub/a.png", np.zeros((4, 4, 1)), "png8", "raw", "x"), "plain file name"),
    (("a.png", np.zeros((4, 4, 1)), "png8", "xyz", "x"), "colorspace"),
])
def test_bad_textures_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        Texture(*args)


def test_two_textures_with_one_name_are_refused():
    pkg = make_package()
    clash = tex("slab_crack_mask.png", np.zeros((4, 4)))
    with pytest.raises(ValueError, match="slab_crack_mask.png: two different textures"):
        dataclasses.replace(pkg, data_maps={**pkg.data_maps, "other": clash})


def bad_cracks(p):
    c = p.cracks
    return dataclasses.replace(c, edges=c.edges + len(c.points))


@pytest.mark.parametrize("field, bad, match", [
    ("normals", lambda p: p.normals * 1.1, "normals: expected unit vectors"),
    ("tangents", lambda p: np.column_stack([p.tangents[:, :3], np.zeros(len(p.uv))]),
     "handedness"),
    ("uv", lambda p: p.uv[:-1], "uv: expected"),
    ("faces", lambda p: p.faces + len(p.positions), "faces: expected indices"),
    ("cracks", bad_cracks, "cracks.edges: expected indices"),
    ("extras", lambda p: {"data_maps": 1}, "reserved"),
    ("extras", lambda p: {"x": float("nan")}, "extras"),
    ("up_axis", lambda p: "X", "up_axis"),
    ("meters_per_unit", lambda p: -1.0, "meters_per_unit"),
])
def test_bad_packages_are_refused(field, bad, match):
    pkg = make_package()
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(pkg, **{field: bad(pkg)})


def test_bad_path_is_refused(tmp_path):
    with pytest.raises(ValueError, match=r"\.glb or \.gltf"):
        write_gltf(make_package(), tmp_path / "slab.obj")
