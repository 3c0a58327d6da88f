"""The glTF writer: Khronos validator (0 errors, 0 warnings), trimesh round trip, the JSON
it writes, byte determinism, data maps in extras and the refusal of non-8-bit textures."""

from __future__ import annotations

import dataclasses
import json
import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from baker.formats.gltf_write import texture_mime_type, write_gltf
from baker.pipeline.tangents import tangent_frames
from baker.formats.images import write_exr, write_png8, write_png16

from baker.formats import gltf_validate as vg
from baker.package import AssetPackage, MaterialMaps

HAS_NODE = shutil.which("node") is not None
needs_node = pytest.mark.skipif(not HAS_NODE, reason="Node.js (`node`) is not on PATH, so the "
                                "Khronos glTF validator cannot run")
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


def make_package(folder: Path, *, name: str = "slab", base_color: Path | None = None,
                 **overrides) -> AssetPackage:
    """Two UV islands (one mirrored), MikkTSpace-style tangents, four textures and three
    data maps written into ``folder``, and five crack segments."""
    folder.mkdir(parents=True, exist_ok=True)
    p0, f0, uv0 = grid_patch(6, 0.0, False)
    p1, f1, uv1 = grid_patch(6, 1.0, True)
    pos = np.concatenate([p0, p1])
    faces = np.concatenate([f0, f1 + len(p0)]).astype(np.int64)
    uv = np.concatenate([uv0, uv1])
    frames = tangent_frames(pos, faces, uv)
    rng = np.random.default_rng(7)
    paths = {k: folder / f"{name}_{k}.png" for k in ("BaseColor", "Normal",
                                                      "OcclusionRoughnessMetallic")}
    write_png8(paths["BaseColor"], rng.random((TEX, TEX, 3)), "sRGB")
    write_png8(paths["Normal"], np.tile([0.5, 0.5, 1.0], (TEX, TEX, 1)), "linear")
    write_png8(paths["OcclusionRoughnessMetallic"], rng.random((TEX, TEX, 3)), "linear")
    data = {"crack_mask": folder / f"{name}_crack_mask.png",
            "cell_id": folder / f"{name}_cell_id.png",
            "depth": folder / f"{name}_depth.exr"}
    write_png8(data["crack_mask"], rng.random((TEX, TEX)), "raw")
    write_png16(data["cell_id"], rng.random((TEX, TEX)), "raw")
    write_exr(data["depth"], rng.random((TEX, TEX)).astype(np.float32), "raw")
    height = folder / f"{name}_height.png"
    write_png16(height, rng.random((TEX, TEX)), "raw")
    maps = MaterialMaps(base_color=base_color or paths["BaseColor"], normal=paths["Normal"],
                        orm=paths["OcclusionRoughnessMetallic"], height=height,
                        height_scale=0.02, height_offset=-0.01)
    crack_points = pos[[3, 10, 17, 24, 60, 61, 62]]
    crack_uv = uv[[3, 10, 17, 24, 60, 61, 62]]
    crack_edges = np.array([[0, 1], [1, 2], [2, 3], [4, 5], [5, 6]], np.int64)
    pkg = AssetPackage(name=name, positions=pos, normals=frames.normals,
                       tangents=frames.tangents, uv=uv, faces=faces, maps=maps, data_maps=data,
                       crack_points=crack_points, crack_uv=crack_uv, crack_edges=crack_edges,
                       extras={"preset": "mud", "seed": 1})
    return dataclasses.replace(pkg, **overrides)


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
    pkg = make_package(root / "src")
    files = {ext: write_gltf(pkg, root / ext / f"slab.{ext}") for ext in ("glb", "gltf")}
    return pkg, files


EXTS = ("glb", "gltf")


# --------------------------------------------------------------------------- validator

@needs_node
@pytest.mark.parametrize("ext", EXTS)
def test_khronos_validator_reports_no_error_and_no_warning(exported, ext):
    pkg, files = exported
    report = assert_valid(files[ext][0])
    # the only expected message: the crack lines' TEXCOORD_0, used by no material
    assert {m.code for m in report.messages} <= {"UNUSED_OBJECT"}, report.format()
    assert report.info["totalTriangleCount"] == len(pkg.faces)
    images = [r for r in report.info["resources"] if r["pointer"].startswith("/images/")]
    assert len(images) == 3 and all(r["image"]["bits"] == 8 for r in images)


@needs_node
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
    trimesh = pytest.importorskip("trimesh")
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
    # base colour resolvable: the texture the material names holds the source file's bytes
    doc, buf = read_document(path)
    pbr = doc["materials"][0]["pbrMetallicRoughness"]
    src = doc["textures"][pbr["baseColorTexture"]["index"]]["source"]
    assert image_bytes(doc, buf, path, src) == pkg.maps.base_color.read_bytes()
    try:
        import PIL  # noqa: F401  trimesh decodes textures with Pillow when installed
    except ImportError:
        pass
    else:
        assert material.baseColorTexture is not None
        assert material.baseColorTexture.size == (TEX, TEX)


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
    assert ind["componentType"] == 5125 and ind["count"] == 2 * len(pkg.crack_edges)
    np.testing.assert_array_equal(accessor_array(doc, buf, lines["indices"]).reshape(-1, 2),
                                  pkg.crack_edges)
    np.testing.assert_allclose(accessor_array(doc, buf, lines["attributes"]["TEXCOORD_0"]),
                               pkg.crack_uv, rtol=0, atol=F32_ATOL)
    trimesh = pytest.importorskip("trimesh")
    path3d = trimesh.load(files[ext][0], force="scene").geometry[f"{pkg.name}_cracks"]
    # trimesh 5.2 reads a LINES primitive as one polyline through all its vertices (it
    # ignores the indices), so only the vertices are comparable there
    assert isinstance(path3d, trimesh.path.Path3D)
    np.testing.assert_allclose(path3d.vertices, pkg.crack_points, rtol=0, atol=1e-6)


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
        assert shipped.read_bytes() == pkg.data_maps[name].read_bytes()
    assert cb["height"] == {"uri": pkg.maps.height.name, "scale": 0.02, "offset": -0.01}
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
    assert glb[0].suffix == ".glb" and len(glb) == 1 + len(pkg.data_maps) + 1   # + height
    assert gltf[0].suffix == ".gltf" and gltf[1] == gltf[0].with_suffix(".bin")
    assert len(gltf) == 2 + 3 + len(pkg.data_maps) + 1
    assert len(set(gltf)) == len(gltf)
    assert sorted(p.name for p in gltf[0].parent.iterdir()) == sorted(p.name for p in gltf)


@pytest.mark.parametrize("ext", EXTS)
def test_bytes_are_deterministic(tmp_path, ext):
    pkg = make_package(tmp_path / "src")
    a = write_gltf(pkg, tmp_path / "a" / f"slab.{ext}")
    b = write_gltf(pkg, tmp_path / "b" / f"slab.{ext}")
    again = write_gltf(pkg, tmp_path / "a" / f"slab.{ext}")
    assert [p.name for p in a] == [p.name for p in b] == [p.name for p in again]
    for x, y in zip(a, b):
        assert x.read_bytes() == y.read_bytes(), x.name
    assert not list((tmp_path / "a").glob(".*.tmp"))


# --------------------------------------------------------------------------- options

@needs_node
def test_directx_normals_z_up_and_units_are_recorded(tmp_path):
    pkg = make_package(tmp_path / "src")
    maps = MaterialMaps(pkg.maps.base_color, pkg.maps.normal, pkg.maps.orm,
                        normal_green_down=True)
    pkg = dataclasses.replace(pkg, maps=maps, up_axis="Z", meters_per_unit=0.01)
    path = write_gltf(pkg, tmp_path / "out" / "slab.glb")[0]
    assert_valid(path)
    doc, _ = read_document(path)
    assert doc["extras"]["crackbake"]["normal_green_down"] is True
    assert doc["materials"][0]["normalTexture"]["extras"] == {
        "crackbake": {"normal_green_down": True}}
    assert "height" not in doc["extras"]["crackbake"]
    for node in doc["nodes"]:
        assert node["scale"] == [0.01] * 3
        np.testing.assert_allclose(node["rotation"], [-np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    trimesh = pytest.importorskip("trimesh")
    scene = trimesh.load(path, force="scene")
    world = scene.graph.get(pkg.name)[0]
    placed = trimesh.transform_points(pkg.positions, world)
    # Z-up (x, y, z) → Y-up (x, z, −y), centimetres → metres
    np.testing.assert_allclose(placed, 0.01 * pkg.positions[:, [0, 2, 1]] * [1, 1, -1],
                               atol=1e-9)


@needs_node
def test_uint32_indices_above_uint16_range(tmp_path):
    """65 535 vertices still fit uint16 (max index 65 534, below the restart value);
    65 536 need uint32."""
    base = make_package(tmp_path / "src", data_maps={}, crack_edges=np.zeros((0, 2), np.int64),
                        crack_points=np.zeros((0, 3)), crack_uv=np.zeros((0, 2)))
    def pad(a, k):
        return np.concatenate([a, np.repeat(a[-1:], k - len(a), axis=0)])

    for k, expect in ((65535, 5123), (65536, 5125)):
        faces = np.concatenate([base.faces, [[0, k - 1, 1]]])
        pkg = dataclasses.replace(base, positions=pad(base.positions, k),
                                  normals=pad(base.normals, k), tangents=pad(base.tangents, k),
                                  uv=pad(base.uv, k), faces=faces)
        path = write_gltf(pkg, tmp_path / f"k{k}" / "big.glb")[0]
        doc, buf = read_document(path)
        prim = doc["meshes"][0]["primitives"][0]
        assert len(doc["meshes"]) == 1
        assert doc["accessors"][prim["indices"]]["componentType"] == expect
        assert accessor_array(doc, buf, prim["indices"]).max() == k - 1
        if expect == 5125:
            assert_valid(path)


def test_textures_inside_the_output_folder_are_referenced_in_place(tmp_path):
    out = tmp_path / "asset"
    pkg = make_package(out / "textures")
    files = write_gltf(pkg, out / "slab.gltf")
    doc, _ = read_document(files[0])
    assert [i["uri"] for i in doc["images"]] == [
        f"textures/{p.name}" for p in (pkg.maps.base_color, pkg.maps.normal, pkg.maps.orm)]
    assert doc["extras"]["crackbake"]["data_maps"]["depth"] == "textures/slab_depth.exr"
    assert sorted(p.name for p in out.iterdir()) == ["slab.bin", "slab.gltf", "textures"]


# --------------------------------------------------------------------------- refusals

@pytest.mark.parametrize("ext", EXTS)
def test_16_bit_base_color_is_refused_naming_the_file(tmp_path, ext):
    bad = tmp_path / "src" / "deep_BaseColor.png"
    bad.parent.mkdir()
    write_png16(bad, np.full((8, 8, 3), 0.5), "sRGB")
    pkg = make_package(tmp_path / "src", base_color=bad)
    with pytest.raises(ValueError, match="deep_BaseColor.png") as err:
        write_gltf(pkg, tmp_path / "out" / f"slab.{ext}")
    assert "16-bit" in str(err.value)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_texture_formats(tmp_path):
    png = tmp_path / "a.png"
    write_png8(png, np.zeros((4, 4)), "raw")
    assert texture_mime_type(png) == "image/png"
    jpeg8 = tmp_path / "a.jpg"
    jpeg8.write_bytes(b"\xff\xd8\xff\xe0\x00\x04ab\xff\xc0\x00\x0b\x08\x00\x04\x00\x04\x01"
                      b"\x01\x11\x00\xff\xd9")
    assert texture_mime_type(jpeg8) == "image/jpeg"
    jpeg12 = tmp_path / "b.jpg"
    jpeg12.write_bytes(jpeg8.read_bytes().replace(b"\xc0\x00\x0b\x08", b"\xc1\x00\x0b\x0c"))
    with pytest.raises(ValueError, match=r"b\.jpg.*12-bit"):
        texture_mime_type(jpeg12)
    exr = tmp_path / "c.exr"
    write_exr(exr, np.zeros((4, 4), np.float32), "raw")
    with pytest.raises(ValueError, match=r"c\.exr.*not a PNG or JPEG"):
        texture_mime_type(exr)


@pytest.mark.parametrize("field, bad, match", [
    ("normals", lambda p: p.normals * 1.1, "normals: expected unit vectors"),
    ("tangents", lambda p: np.column_stack([p.tangents[:, :3], np.zeros(len(p.uv))]),
     "handedness"),
    ("uv", lambda p: p.uv[:-1], "uv: expected"),
    ("faces", lambda p: p.faces + len(p.positions), "faces: expected indices"),
    ("crack_edges", lambda p: p.crack_edges + len(p.crack_points),
     "crack_edges: expected indices"),
    ("extras", lambda p: {"data_maps": 1}, "reserved"),
    ("extras", lambda p: {"x": float("nan")}, "extras"),
    ("up_axis", lambda p: "X", "up_axis"),
])
def test_bad_packages_are_refused(tmp_path, field, bad, match):
    pkg = make_package(tmp_path / "src")
    with pytest.raises(ValueError, match=match):
        write_gltf(dataclasses.replace(pkg, **{field: bad(pkg)}), tmp_path / "out" / "slab.glb")
    assert not (tmp_path / "out" / "slab.glb").exists()


def test_bad_path_and_missing_texture(tmp_path):
    pkg = make_package(tmp_path / "src")
    with pytest.raises(ValueError, match=r"\.glb or \.gltf"):
        write_gltf(pkg, tmp_path / "slab.obj")
    maps = MaterialMaps(tmp_path / "missing.png", pkg.maps.normal, pkg.maps.orm)
    with pytest.raises(FileNotFoundError, match="missing.png"):
        write_gltf(dataclasses.replace(pkg, maps=maps), tmp_path / "o" / "s.glb")
