"""USD writer: UsdValidation, round trip through pxr, usdz layout, deterministic bytes.

The asset is synthetic: two 4×4 UV-mapped grids in the y = 0 plane (the second with
mirrored u, so the tangent handedness takes both signs), tangents from
:func:`baker.pipeline.tangents.tangent_frames`, 8×8 textures, a 16-bit height map, one data
map and three crack segments.
"""

from __future__ import annotations

import struct
import zipfile
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal
from pxr import Ar, Sdf, Usd, UsdGeom, UsdShade

from baker.formats.images import decode_image, stored_values
from baker.formats.usd_validate import validate_usd
from baker.formats.usd_write import write_usd
from baker.formats.write import write_textures
from baker.package.asset import AssetPackage, CrackGraph, MaterialMaps, Texture
from baker.pipeline.tangents import tangent_frames

FORMATS = ("usda", "usdc", "usdz")
#: float32 storage of float64 inputs (relative round-off ~6e-8; values here are O(1)).
F32_ATOL = 1e-6
EXTRAS = {"preset": "mud", "seed": 7, "scale": 0.5, "tool_version": "0.1.0",
          "sizes": [256, 512], "tags": ["a", "b"], "nothing": None}


def _grid(n: int, x0: float, u0: float, u1: float):
    """(positions, faces, uv) of an n×n grid on [x0, x0+1] × {0} × [0, 1], CCW seen from +y."""
    s = np.linspace(0.0, 1.0, n + 1)
    gx, gz = np.meshgrid(s, s, indexing="xy")
    pos = np.column_stack([x0 + gx.ravel(), np.zeros(gx.size), gz.ravel()])
    uv = np.column_stack([u0 + (u1 - u0) * gx.ravel(), gz.ravel()])
    faces = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            b, c = a + 1, a + n + 1
            faces += [[a, c, b], [b, c, c + 1]]
    return pos, np.array(faces, np.int64), uv


def tex(file: str, pixels, encoding: str = "png8", colorspace: str = "linear") -> Texture:
    px = np.asarray(pixels, np.float32)
    return Texture(file, px[..., None] if px.ndim == 2 else px, encoding, colorspace, "test")


def make_package(*, name="3 rock-wall", height=True, green_down=False, cracks=True,
                 up_axis="Y") -> AssetPackage:
    """The synthetic asset, in memory."""
    p1, f1, t1 = _grid(4, 0.0, 0.0, 0.5)
    p2, f2, t2 = _grid(4, 1.25, 1.0, 0.5)  # mirrored island: handedness −1
    pos = np.vstack([p1, p2])
    faces = np.vstack([f1, f2 + len(p1)])
    uv = np.vstack([t1, t2])
    fr = tangent_frames(pos, faces, uv)
    rng = np.random.default_rng(3)
    maps = MaterialMaps(
        base_color=tex("Rock_BaseColor.png", rng.random((8, 8, 3)), colorspace="sRGB"),
        normal=tex("Rock_Normal.png", np.tile([0.5, 0.5, 1.0], (8, 8, 1))),
        orm=tex("Rock_OcclusionRoughnessMetallic.png", np.tile([1.0, 0.8, 0.0], (8, 8, 1))),
        height=tex("Rock_Height.png", rng.random((8, 8)), "png16") if height else None,
        height_scale=0.02, height_offset=-0.01, normal_green_down=green_down)
    depth = tex("Rock_Depth.png", rng.random((8, 8)), "png16")
    crack_graph = CrackGraph()
    if cracks:
        cp = np.array([[0.1, 0.0, 0.1], [0.5, 0.0, 0.5], [0.9, 0.0, 0.2], [1.5, 0.0, 0.5]])
        cu = np.array([[0.05, 0.1], [0.25, 0.5], [0.45, 0.2], [0.8, 0.5]])
        crack_graph = CrackGraph(cp, cu, np.array([[0, 1], [1, 2], [2, 3]]), np.array([""] * 4),
                                 np.arange(1, 4), np.ones(3), np.zeros(3, np.int64),
                                 np.zeros(3), 3)
    return AssetPackage(
        name=name, file_stem="rock", positions=pos, normals=fr.normals, tangents=fr.tangents,
        uv=uv, faces=faces, maps=maps, data_maps={"depth": depth}, cracks=crack_graph,
        up_axis=up_axis, meters_per_unit=0.01, extras=EXTRAS)


def write(pkg: AssetPackage, path: Path) -> list[Path]:
    """The textures beside ``path``, then the asset (what write_package does)."""
    write_textures(pkg, path.parent)
    return write_usd(pkg, path)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """The package and each format written once, each in its own folder."""
    root = tmp_path_factory.mktemp("usd")
    pkg = make_package()
    out = {}
    for fmt in FORMATS:
        folder = root / fmt
        folder.mkdir()
        out[fmt] = write(pkg, folder / f"rock.{fmt}")
    return pkg, out


def _open(path: Path):
    stage = Usd.Stage.Open(str(path))
    assert stage is not None
    return stage


def _textures(stage) -> dict[str, UsdShade.Shader]:
    return {p.GetName(): UsdShade.Shader(p) for p in stage.Traverse()
            if p.IsA(UsdShade.Shader) and UsdShade.Shader(p).GetIdAttr().Get() == "UsdUVTexture"}


# --------------------------------------------------------------------------- validation

@pytest.mark.parametrize("fmt", FORMATS)
def test_usd_validation_reports_no_errors(written, fmt):
    report = validate_usd(written[1][fmt][0])
    print(f"{fmt} errors:", *report.errors, sep="\n  ")
    print(f"{fmt} warnings:", *report.warnings, sep="\n  ")
    assert report.errors == []
    assert report.ok


def test_validator_reports_missing_stage_metadata(tmp_path):
    # proves the 0-error result above is not vacuous
    bare = tmp_path / "bare.usda"
    bare.write_text('#usda 1.0\n\ndef Xform "A"\n{\n}\n')
    report = validate_usd(bare)
    assert not report.ok
    text = "\n".join(report.errors)
    assert "upAxis" in text or "metersPerUnit" in text
    assert "defaultPrim" in text


def test_validator_reports_unreadable_file(tmp_path):
    bad = tmp_path / "bad.usda"
    bad.write_text("not a usd layer")
    report = validate_usd(bad)
    assert len(report.errors) == 1 and report.errors[0].startswith("open:")
    with pytest.raises(FileNotFoundError):
        validate_usd(tmp_path / "missing.usda")


def test_validator_reports_compressed_usdz(written, tmp_path):
    src = written[1]["usdz"][0]
    bad = tmp_path / "bad.usdz"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            zout.writestr(info.filename, zin.read(info))
    assert not validate_usd(bad).ok


def test_green_down_normal_map_flips_green_and_only_warns(tmp_path):
    pkg = make_package(green_down=True)
    path = write(pkg, tmp_path / "rock.usda")[0]
    stage = _open(path)
    tex = _textures(stage)["NormalTex"]
    assert tuple(tex.GetInput("scale").Get()) == (2, -2, 2, 1)
    assert tuple(tex.GetInput("bias").Get()) == (-1, 1, -1, 0)
    # UsdValidation's NormalMapTextureValidator flags the non-standard scale as a warning
    report = validate_usd(path)
    assert report.errors == []
    assert any("NormalMapTextureValidator" in w for w in report.warnings)


# --------------------------------------------------------------------------- round trip

@pytest.mark.parametrize("fmt", FORMATS)
def test_stage_metadata(written, fmt):
    out = written[1]
    stage = _open(out[fmt][0])
    assert UsdGeom.GetStageUpAxis(stage) == "Y"
    assert UsdGeom.GetStageMetersPerUnit(stage) == pytest.approx(0.01)
    root = stage.GetDefaultPrim()
    assert root.GetPath() == Sdf.Path("/_3_rock_wall")  # "3 rock-wall" made an identifier
    assert root.IsA(UsdGeom.Xform)
    assert Usd.ModelAPI(root).GetKind() == "component"
    data = root.GetCustomDataByKey("crackbake")
    extras = data["extras"]
    assert extras["preset"] == "mud" and extras["seed"] == 7 and extras["scale"] == 0.5
    assert list(extras["sizes"]) == [256, 512] and list(extras["tags"]) == ["a", "b"]
    assert extras["nothing"] == "null"  # JSON text for what USD cannot hold
    depth = data["dataMaps"]["depth"]
    assert depth.path == "./Rock_Depth.png"
    assert depth.resolvedPath  # shipped beside the layer / inside the usdz


@pytest.mark.parametrize("fmt", FORMATS)
def test_mesh_round_trip(written, fmt):
    pkg, out = written
    stage = _open(out[fmt][0])
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/_3_rock_wall/Mesh"))
    assert mesh
    counts = np.array(mesh.GetFaceVertexCountsAttr().Get())
    assert len(counts) == len(pkg.faces) and np.all(counts == 3)
    assert_array_equal(np.array(mesh.GetFaceVertexIndicesAttr().Get()).reshape(-1, 3),
                       pkg.faces)
    assert mesh.GetOrientationAttr().Get() == "rightHanded"
    assert mesh.GetSubdivisionSchemeAttr().Get() == "none"
    assert_allclose(np.array(mesh.GetPointsAttr().Get()), pkg.positions, atol=F32_ATOL)
    assert mesh.GetNormalsInterpolation() == "vertex"
    assert_allclose(np.array(mesh.GetNormalsAttr().Get()), pkg.normals, atol=F32_ATOL)
    extent = np.array(mesh.GetExtentAttr().Get())
    assert_allclose(extent, [pkg.positions.min(0), pkg.positions.max(0)], atol=F32_ATOL)

    primvars = UsdGeom.PrimvarsAPI(mesh)
    st = primvars.GetPrimvar("st")
    assert st.GetInterpolation() == "vertex"
    assert st.GetTypeName() == Sdf.ValueTypeNames.TexCoord2fArray
    expected = np.column_stack([pkg.uv[:, 0], 1.0 - pkg.uv[:, 1]])  # t' = 1 − v
    assert_allclose(np.array(st.Get()), expected, atol=F32_ATOL)

    tangents = primvars.GetPrimvar("tangents")
    signs = primvars.GetPrimvar("tangentSigns")
    assert tangents.GetInterpolation() == signs.GetInterpolation() == "vertex"
    assert tangents.GetTypeName() == Sdf.ValueTypeNames.Float3Array
    assert signs.GetTypeName() == Sdf.ValueTypeNames.FloatArray
    assert_allclose(np.array(tangents.Get()), pkg.tangents[:, :3], atol=F32_ATOL)
    assert_array_equal(np.array(signs.Get()), pkg.tangents[:, 3])
    assert set(np.unique(pkg.tangents[:, 3])) == {-1.0, 1.0}  # both handedness tested


@pytest.mark.parametrize("fmt", FORMATS)
def test_material_bound_and_wired(written, fmt):
    out = written[1]
    stage = _open(out[fmt][0])
    mesh = stage.GetPrimAtPath("/_3_rock_wall/Mesh")
    assert mesh.HasAPI(UsdShade.MaterialBindingAPI)
    material, _ = UsdShade.MaterialBindingAPI(mesh).ComputeBoundMaterial()
    assert material and material.GetPath() == Sdf.Path("/_3_rock_wall/Looks/Material")
    surface = material.ComputeSurfaceSource()[0]
    assert surface.GetIdAttr().Get() == "UsdPreviewSurface"

    def source(slot):
        src, out_name, _ = surface.GetInput(slot).GetConnectedSource()
        return src.GetPath().name, out_name

    assert source("diffuseColor") == ("BaseColorTex", "rgb")
    assert source("normal") == ("NormalTex", "rgb")
    assert source("occlusion") == ("ORMTex", "r")
    assert source("roughness") == ("ORMTex", "g")
    assert source("metallic") == ("ORMTex", "b")
    assert source("displacement") == ("HeightTex", "r")
    assert material.ComputeDisplacementSource()[0].GetPath() == surface.GetPath()

    reader = UsdShade.Shader(stage.GetPrimAtPath("/_3_rock_wall/Looks/Material/stReader"))
    assert reader.GetIdAttr().Get() == "UsdPrimvarReader_float2"
    varname = reader.GetInput("varname")
    assert varname.GetTypeName() == Sdf.ValueTypeNames.String
    assert varname.GetConnectedSource()[1] == "frame:stPrimvarName"
    assert material.GetInput("frame:stPrimvarName").Get() == "st"

    tex = _textures(stage)
    assert set(tex) == {"BaseColorTex", "NormalTex", "ORMTex", "HeightTex"}
    spaces = {n: t.GetInput("sourceColorSpace").Get() for n, t in tex.items()}
    assert spaces == {"BaseColorTex": "sRGB", "NormalTex": "raw", "ORMTex": "raw",
                      "HeightTex": "raw"}
    for t in tex.values():
        assert t.GetInput("wrapS").Get() == "repeat" and t.GetInput("wrapT").Get() == "repeat"
        assert t.GetInput("st").GetConnectedSource()[0].GetPath() == reader.GetPath()
    assert tuple(tex["NormalTex"].GetInput("scale").Get()) == (2, 2, 2, 1)
    assert tuple(tex["NormalTex"].GetInput("bias").Get()) == (-1, -1, -1, 0)
    assert tex["HeightTex"].GetInput("scale").Get()[0] == pytest.approx(0.02)
    assert tex["HeightTex"].GetInput("bias").Get()[0] == pytest.approx(-0.01)


@pytest.mark.parametrize("fmt", FORMATS)
def test_texture_paths_resolve(written, fmt):
    pkg, out = written
    layer_path = out[fmt][0]
    stage = _open(layer_path)
    sources = {"BaseColorTex": pkg.maps.base_color, "NormalTex": pkg.maps.normal,
               "ORMTex": pkg.maps.orm, "HeightTex": pkg.maps.height}
    for name, shader in _textures(stage).items():
        asset = shader.GetInput("file").Get()
        assert asset.path == "./" + sources[name].file  # layer-relative
        assert asset.resolvedPath, f"{name}: {asset.path} does not resolve"
        if fmt == "usdz":
            assert asset.resolvedPath == f"{layer_path}[{sources[name].file}]"
            blob = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(asset.resolvedPath))
            data = bytes(memoryview(blob.GetBuffer()))
        else:
            assert Path(asset.resolvedPath) == layer_path.parent / sources[name].file
            data = Path(asset.resolvedPath).read_bytes()
        t = sources[name]
        assert_array_equal(decode_image(data, t.file), stored_values(t.pixels, t.encoding))


@pytest.mark.parametrize("fmt", FORMATS)
def test_crack_curves(written, fmt):
    pkg, out = written
    stage = _open(out[fmt][0])
    curves = UsdGeom.BasisCurves(stage.GetPrimAtPath("/_3_rock_wall/Cracks"))
    assert curves
    assert curves.GetTypeAttr().Get() == "linear"
    assert curves.GetWrapAttr().Get() == "nonperiodic"
    counts = np.array(curves.GetCurveVertexCountsAttr().Get())
    assert len(counts) == len(pkg.cracks.edges) and np.all(counts == 2)
    ends = pkg.cracks.edges.reshape(-1)
    assert_allclose(np.array(curves.GetPointsAttr().Get()), pkg.cracks.points[ends],
                    atol=F32_ATOL)
    widths = np.array(curves.GetWidthsAttr().Get())
    assert len(widths) == 1 and widths[0] > 0
    assert curves.GetWidthsInterpolation() == "constant"
    st = UsdGeom.PrimvarsAPI(curves).GetPrimvar("st")
    assert st.GetInterpolation() == "vertex"
    uv = pkg.cracks.uv[ends]
    assert_allclose(np.array(st.Get()), np.column_stack([uv[:, 0], 1 - uv[:, 1]]),
                    atol=F32_ATOL)


def test_no_cracks_no_height(tmp_path):
    pkg = make_package(height=False, cracks=False, up_axis="Z")
    path = write(pkg, tmp_path / "rock.usdc")[0]
    stage = _open(path)
    assert UsdGeom.GetStageUpAxis(stage) == "Z"
    assert not stage.GetPrimAtPath("/_3_rock_wall/Cracks")
    assert "HeightTex" not in _textures(stage)
    material = UsdShade.Material(stage.GetPrimAtPath("/_3_rock_wall/Looks/Material"))
    assert not material.GetDisplacementOutput().HasConnectedSource()
    assert validate_usd(path).errors == []


# --------------------------------------------------------------------------- files

def test_usdz_layout(written):
    path = written[1]["usdz"][0]
    raw = path.read_bytes()
    with zipfile.ZipFile(path) as z:
        infos = z.infolist()
        assert infos[0].filename == "rock.usdc"  # default layer first
        names = {i.filename for i in infos}
        assert names == {"rock.usdc", "Rock_BaseColor.png", "Rock_Normal.png", "Rock_Height.png",
                         "Rock_OcclusionRoughnessMetallic.png", "Rock_Depth.png"}
        for info in infos:
            assert info.compress_type == zipfile.ZIP_STORED, info.filename
            # data offset from the local header: 30 bytes + name + extra field
            name_len, extra_len = struct.unpack("<HH", raw[info.header_offset + 26:
                                                          info.header_offset + 30])
            offset = info.header_offset + 30 + name_len + extra_len
            assert offset % 64 == 0, info.filename
            assert raw[offset:offset + info.file_size] == z.read(info)
            # a fixed time stamp, not the clock (see test_deterministic_bytes)
            assert info.date_time == (2000, 1, 1, 0, 0, 0)


def test_layer_files_beside_and_atomic(written):
    out = written[1]
    for fmt in ("usda", "usdc"):
        files = out[fmt]
        folder = files[0].parent
        assert [f.name for f in files] == [
            f"rock.{fmt}", "Rock_BaseColor.png", "Rock_Normal.png",
            "Rock_OcclusionRoughnessMetallic.png", "Rock_Height.png", "Rock_Depth.png"]
        # nothing else left behind (no temporary names)
        assert sorted(p.name for p in folder.iterdir()) == sorted(f.name for f in files)
    left = sorted(p.name for p in out["usdz"][0].parent.iterdir())   # the textures and the usdz
    assert left == sorted([f.name for f in out["usda"][1:]] + ["rock.usdz"])


def test_textures_must_be_written_first(tmp_path):
    with pytest.raises(FileNotFoundError, match="Rock_BaseColor.png"):
        write_usd(make_package(), tmp_path / "rock.usda")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("fmt", FORMATS)
def test_deterministic_bytes(written, tmp_path, fmt):
    # usdc embeds nothing time-dependent; the usdz packager copies file mtimes into the zip
    # headers, which the writer pins (usd_write.USDZ_ENTRY_TIME)
    pkg, out = written
    again = write(pkg, tmp_path / f"rock.{fmt}")[0]
    assert again.read_bytes() == out[fmt][0].read_bytes()


def test_rewrite_replaces(tmp_path):
    pkg = make_package()
    path = tmp_path / "rock.usda"
    write(pkg, path)
    first = path.read_bytes()
    write(make_package(cracks=False), path)
    assert path.read_bytes() != first and b"BasisCurves" not in path.read_bytes()


# --------------------------------------------------------------------------- bad input

def test_bad_inputs(tmp_path):
    pkg = make_package()
    with pytest.raises(ValueError, match="path"):
        write_usd(pkg, tmp_path / "rock.gltf")
    with pytest.raises(FileNotFoundError, match="folder"):
        write_usd(pkg, tmp_path / "missing" / "rock.usda")
    write_textures(pkg, tmp_path)
    with pytest.raises(ValueError, match="crack_width"):
        write_usd(pkg, tmp_path / "rock.usda", crack_width=float("nan"))
    assert not list(tmp_path.glob("*.usd*")) and not list(tmp_path.glob(".*"))
