"""USD writer: an :class:`~baker.package.asset.AssetPackage` as ``.usda``, ``.usdc`` or ``.usdz``.

Layout of the stage (``<Name>`` is ``pkg.name`` made a valid identifier)::

    /<Name>                     Xform, kind = component, the defaultPrim;
                                customData["crackbake"] = {extras, dataMaps}
    /<Name>/Mesh                Mesh: points, faceVertexCounts/Indices (rightHanded, the
                                counter-clockwise triangles as given), normals (vertex),
                                primvars:st, primvars:tangents, primvars:tangentSigns,
                                subdivisionScheme = none, extent; material:binding
    /<Name>/Cracks              BasisCurves (linear, nonperiodic, purpose = guide), one
                                2-point curve per crack edge; absent without cracks
    /<Name>/Looks/Material      Material (inputs:frame:stPrimvarName = "st")
        PreviewSurface          UsdPreviewSurface
        stReader                UsdPrimvarReader_float2 (varname ← frame:stPrimvarName)
        BaseColorTex            UsdUVTexture → diffuseColor (sRGB)
        NormalTex               UsdUVTexture → normal (raw, scale 2 / bias −1)
        ORMTex                  UsdUVTexture → occlusion (r), roughness (g), metallic (b)
        HeightTex               UsdUVTexture → displacement (r), only with ``maps.height``

Stage metadata: ``upAxis``, ``metersPerUnit``, ``defaultPrim`` (UsdValidation reports each
missing one; docs/conventions.md "USD stage").

Texture coordinates.  ``pkg.uv`` follows glTF ((0, 0) top-left, v down); USD's ``st`` has
its origin at the bottom-left, so ``st = (u, 1 − v)`` (docs/conventions.md "UV origin").  The same
flip is applied to the crack curves' ``primvars:st``.

Tangent frame.  ``primvars:tangents`` (float3[], vertex) holds ``pkg.tangents[:, :3]`` and
``primvars:tangentSigns`` (float[], vertex) its handedness ``w = ±1``; the bitangent is
``cross(N, T) · w`` (docs/conventions.md "tangent basis").  The tangent points toward +u = +s and
the bitangent toward −v (glTF) = +t (USD), so the frame reads the same in both conventions
and a +Y-green normal map needs no change beyond the ``st`` flip.  UsdPreviewSurface has no
tangent input: renderers that derive tangents from ``st`` get the same frame up to the
MikkTSpace differences noted in :mod:`baker.pipeline.tangents`; the primvars let a pipeline
use ours.

Material.  Every texture input has ``wrapS = wrapT = "repeat"`` set explicitly (readers
differ on the fallback) and ``sourceColorSpace`` set: "sRGB" for the base colour, "raw" for
the data maps.  The 8-bit normal map is decoded with scale (2, 2, 2, 1) and bias
(−1, −1, −1, 0); a DirectX map (``maps.normal_green_down``) is turned into USD's +Y by
scale (2, −2, 2, 1) and bias (−1, 1, −1, 0).  The height map drives ``displacement`` with
scale = ``height_scale`` and bias = ``height_offset`` (on r, g and b alike; r is read), and
the Material's ``outputs:displacement`` is connected, as UsdPreviewSurface requires.

Data maps (``pkg.data_maps``) are shipped beside the layer (and inside the ``.usdz``) and
named, as layer-relative asset paths, in the root prim's ``customData["crackbake"]
["dataMaps"]``; they are bound to no material input (the height map, when it is also the
material's ``maps.height``, is bound to displacement through that field only).  Asset-valued
custom data is what UsdUtils' dependency walk follows, so the usdz packager picks them up.
``pkg.extras`` is stored under ``customData["crackbake"]["extras"]`` as a native
dictionary; values USD cannot hold (``None``, mixed or nested lists) are stored as their JSON
text.  Custom data on the root prim (not the layer) travels with a reference to the asset.

Crack curves are authored with ``purpose = "guide"``: the cracks are already in the
textures, and drawing the curves over the surface by default would double them.  The
curves carry no width in :class:`~baker.package.asset.AssetPackage`; ``crack_width`` (mesh units)
defaults to :data:`CRACK_WIDTH_FRACTION` of the mesh's bounding-box diagonal.

Files.  Textures are files beside the layer (written first, by
:func:`baker.formats.write.write_textures`), referenced by ``./<file name>``.  For
``.usdz`` a ``.usdc`` layer and copies of the textures are staged in a temporary folder and
packaged with ``UsdUtils.CreateNewUsdzPackage`` (stored, 64-byte aligned, the layer
first).  Every output goes through a temporary name in the destination folder and is
renamed into place (:mod:`baker.formats.atomic`), so a failed write leaves no partial
file.

Determinism.  ``.usda`` and ``.usdc`` bytes depend only on the package (Sdf writes fields
in a fixed order; nothing time-dependent is written).  The usdz packager stamps each zip
entry with its source file's modification time (converted with the local time zone), so the
staged files get a fixed modification time of :data:`USDZ_ENTRY_TIME` local time first;
usdz bytes then depend only on the package and the asset's file name.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from baker.package.asset import AssetPackage, Texture

from .atomic import replace_via_temp

#: Formats :func:`write_usd` writes, by file suffix.
SUFFIXES = (".usda", ".usdc", ".usdz")
#: Default crack-curve width as a fraction of the mesh's bounding-box diagonal: thin enough
#: to read as a line on any asset size, wide enough to be drawn (the package has no width).
CRACK_WIDTH_FRACTION = 1.0e-3
#: Zip time stamp of every usdz entry (local time, as the packager converts mtimes): a
#: fixed date so that usdz bytes do not depend on when the files were written.
USDZ_ENTRY_TIME = (2000, 1, 1, 0, 0, 0)
#: Handedness values may differ from ±1 by this much (float round-off in upstream code).
TANGENT_SIGN_TOLERANCE = 1.0e-6

_INSTALL_HINT = 'writing USD needs usd-core: pip install "usd-core>=26.8,<27"'

#: UsdUVTexture scale/bias decoding an 8-bit normal map to [-1, 1] (+Y green, and DirectX).
_NORMAL_SCALE_BIAS = {
    False: ((2.0, 2.0, 2.0, 1.0), (-1.0, -1.0, -1.0, 0.0)),
    True: ((2.0, -2.0, 2.0, 1.0), (-1.0, 1.0, -1.0, 0.0)),
}


def _require_usd() -> None:
    """Import pxr or fail with what to install (usd-core is needed only when USD is written)."""
    try:
        import pxr.Usd  # noqa: F401
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(_INSTALL_HINT) from exc


# --------------------------------------------------------------------------- public API

def write_usd(pkg: AssetPackage, path, *, crack_width: float | None = None) -> list[Path]:
    """Write ``pkg`` as a USD asset (see module notes for the layout).

    Parameters
    ----------
    pkg : AssetPackage
        The mesh, its material maps, data maps and crack curves; its textures must
        already be written beside ``path`` (:func:`baker.formats.write.write_textures`).
    path : str or os.PathLike
        Destination ending in ``.usda``, ``.usdc`` or ``.usdz``; its folder must exist.
    crack_width : float, optional
        Width of the crack curves in mesh units (default: :data:`CRACK_WIDTH_FRACTION` of
        the bounding-box diagonal of ``pkg.positions``).

    Returns
    -------
    list of pathlib.Path
        The files that make up the asset: the layer (or ``.usdz``) first, then, for
        ``.usda`` / ``.usdc``, every texture and data map beside it (each file once) in the
        order base colour, normal, ORM, height, ``pkg.data_maps``.

    Raises
    ------
    ValueError
        For a bad suffix or crack width.
    FileNotFoundError
        When a texture is not beside ``path`` or the destination folder does not exist.
    ImportError
        When usd-core is not installed.
    """
    _require_usd()
    dest = Path(path)
    suffix = dest.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"path: expected a name ending in one of {SUFFIXES}, got {str(dest)!r}")
    if not dest.parent.is_dir():
        raise FileNotFoundError(f"path: folder {str(dest.parent)!r} does not exist")
    if crack_width is None:
        lo, hi = pkg.positions.min(axis=0), pkg.positions.max(axis=0)
        crack_width = CRACK_WIDTH_FRACTION * float(np.linalg.norm(hi - lo))
    if not (math.isfinite(crack_width) and crack_width >= 0.0):
        raise ValueError(f"crack_width: expected a finite width ≥ 0, got {crack_width!r}")
    files = _texture_files(pkg, dest.parent)
    layer = build_layer(pkg, crack_width)
    if suffix == ".usdz":
        _write_usdz(layer, files, dest)
        return [dest]
    replace_via_temp(dest, lambda tmp: _export(layer, tmp, dest), keep_suffix=True)
    return [dest, *files]


def build_layer(pkg: AssetPackage, crack_width: float):
    """Author the asset into a new anonymous ``Sdf.Layer`` (nothing is written to disk).

    Parameters
    ----------
    pkg : AssetPackage
        The asset; textures are referenced by their file names beside the layer.
    crack_width : float
        Crack-curve width in mesh units.

    Returns
    -------
    pxr.Sdf.Layer
        The root layer, in ``.usda`` format (exported to any suffix by the caller).
    """
    from pxr import Kind, Sdf, Usd, UsdGeom, UsdShade

    layer = Sdf.Layer.CreateAnonymous(".usda")
    stage = Usd.Stage.Open(layer)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y if pkg.up_axis == "Y" else UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, float(pkg.meters_per_unit))

    root = UsdGeom.Xform.Define(stage, Sdf.Path.absoluteRootPath.AppendChild(prim_name(pkg.name)))
    stage.SetDefaultPrim(root.GetPrim())
    Usd.ModelAPI(root.GetPrim()).SetKind(Kind.Tokens.component)

    def rel(t: Texture) -> str:
        return "./" + t.file

    mesh = _author_mesh(stage, root.GetPath().AppendChild("Mesh"), pkg)
    material = _author_material(stage, root.GetPath().AppendPath(Sdf.Path("Looks/Material")),
                                pkg, rel)
    UsdShade.MaterialBindingAPI.Apply(mesh.GetPrim()).Bind(material)
    if len(pkg.cracks.edges):
        _author_cracks(stage, root.GetPath().AppendChild("Cracks"), pkg, crack_width)
    _author_custom_data(root.GetPrim(), pkg, rel)
    return layer


def prim_name(name: str) -> str:
    """Make ``name`` a valid USD prim name.

    Every character outside ASCII letters, digits and ``_`` becomes ``_``, and a leading
    digit gets a ``_`` prefix (``"3 rock-wall"`` → ``"_3_rock_wall"``;
    ``Tf.MakeValidIdentifier`` would replace the digit).  ASCII only, although USD ≥ 24
    accepts Unicode identifiers: older readers do not.
    """
    out = re.sub(r"[^A-Za-z0-9_]", "_", name)
    if not out:
        return "_"
    return "_" + out if out[0].isdigit() else out


# --------------------------------------------------------------------------- files

def _texture_files(pkg: AssetPackage, folder: Path) -> list[Path]:
    """The files of the package's textures beside the layer, in the order base colour,
    normal, ORM, height, data maps (each once); FileNotFoundError for a missing one."""
    out = []
    for t in pkg.textures():
        if any(t is f for f in pkg.frames):
            continue
        f = folder / t.file
        if not f.is_file():
            raise FileNotFoundError(f"{f}: texture {t.file} is not beside the layer (write "
                                    f"the package's textures first)")
        out.append(f)
    return out


# --------------------------------------------------------------------------- authoring

def _st(uv: np.ndarray) -> np.ndarray:
    """glTF (u, v), origin top-left → USD st = (u, 1 − v), origin bottom-left."""
    uv = np.asarray(uv, np.float64)
    return np.column_stack([uv[:, 0], 1.0 - uv[:, 1]]).astype(np.float32)


def _author_mesh(stage, path, pkg: AssetPackage):
    from pxr import Sdf, UsdGeom, Vt

    mesh = UsdGeom.Mesh.Define(stage, path)
    points = np.ascontiguousarray(pkg.positions, np.float32)
    faces = np.asarray(pkg.faces)
    if faces.max() > np.iinfo(np.int32).max:
        raise ValueError("faces: more vertices than a USD int index holds")
    vp = Vt.Vec3fArray.FromNumpy(points)
    mesh.CreatePointsAttr(vp)
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(
        np.ascontiguousarray(faces.reshape(-1), np.int32)))
    mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)
    mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
    mesh.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(pkg.normals, np.float32)))
    mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
    mesh.CreateExtentAttr(UsdGeom.Mesh.ComputeExtent(vp))

    primvars = UsdGeom.PrimvarsAPI(mesh)
    primvars.CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray,
                           UsdGeom.Tokens.vertex).Set(Vt.Vec2fArray.FromNumpy(_st(pkg.uv)))
    tangents = np.asarray(pkg.tangents, np.float64)
    primvars.CreatePrimvar("tangents", Sdf.ValueTypeNames.Float3Array, UsdGeom.Tokens.vertex).Set(
        Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(tangents[:, :3], np.float32)))
    primvars.CreatePrimvar("tangentSigns", Sdf.ValueTypeNames.FloatArray,
                           UsdGeom.Tokens.vertex).Set(
        Vt.FloatArray.FromNumpy(np.where(tangents[:, 3] < 0.0, -1.0, 1.0).astype(np.float32)))
    return mesh


def _texture(material, name: str, file: str, colorspace: str, st_output, outputs):
    """A UsdUVTexture under ``material`` reading ``file`` at ``st``; returns the shader."""
    from pxr import Sdf, UsdShade

    tex = UsdShade.Shader.Define(material.GetPrim().GetStage(),
                                 material.GetPath().AppendChild(name))
    tex.CreateIdAttr("UsdUVTexture")
    tex.CreateInput("file", Sdf.ValueTypeNames.Asset).Set(Sdf.AssetPath(file))
    tex.CreateInput("st", Sdf.ValueTypeNames.Float2).ConnectToSource(st_output)
    tex.CreateInput("wrapS", Sdf.ValueTypeNames.Token).Set("repeat")
    tex.CreateInput("wrapT", Sdf.ValueTypeNames.Token).Set("repeat")
    tex.CreateInput("sourceColorSpace", Sdf.ValueTypeNames.Token).Set(colorspace)
    for out in outputs:
        tex.CreateOutput(out, Sdf.ValueTypeNames.Float3 if out == "rgb"
                         else Sdf.ValueTypeNames.Float)
    return tex


def _author_material(stage, path, pkg: AssetPackage, rel):
    from pxr import Gf, Sdf, UsdGeom, UsdShade

    UsdGeom.Scope.Define(stage, path.GetParentPath())
    material = UsdShade.Material.Define(stage, path)
    st_name = material.CreateInput("frame:stPrimvarName", Sdf.ValueTypeNames.String)
    st_name.Set("st")

    surface = UsdShade.Shader.Define(stage, path.AppendChild("PreviewSurface"))
    surface.CreateIdAttr("UsdPreviewSurface")
    material.CreateSurfaceOutput().ConnectToSource(
        surface.CreateOutput("surface", Sdf.ValueTypeNames.Token))

    reader = UsdShade.Shader.Define(stage, path.AppendChild("stReader"))
    reader.CreateIdAttr("UsdPrimvarReader_float2")
    reader.CreateInput("varname", Sdf.ValueTypeNames.String).ConnectToSource(st_name)
    st = reader.CreateOutput("result", Sdf.ValueTypeNames.Float2)

    m = pkg.maps
    base = _texture(material, "BaseColorTex", rel(m.base_color), "sRGB", st, ["rgb"])
    surface.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(
        base.GetOutput("rgb"))

    normal = _texture(material, "NormalTex", rel(m.normal), "raw", st, ["rgb"])
    scale, bias = _NORMAL_SCALE_BIAS[bool(m.normal_green_down)]
    normal.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*scale))
    normal.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(*bias))
    surface.CreateInput("normal", Sdf.ValueTypeNames.Normal3f).ConnectToSource(
        normal.GetOutput("rgb"))

    orm = _texture(material, "ORMTex", rel(m.orm), "raw", st, ["r", "g", "b"])
    for slot, channel in (("occlusion", "r"), ("roughness", "g"), ("metallic", "b")):
        surface.CreateInput(slot, Sdf.ValueTypeNames.Float).ConnectToSource(
            orm.GetOutput(channel))

    if m.height is not None:
        height = _texture(material, "HeightTex", rel(m.height), "raw", st, ["r"])
        s, o = float(m.height_scale), float(m.height_offset)
        height.CreateInput("scale", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(s, s, s, 1.0))
        height.CreateInput("bias", Sdf.ValueTypeNames.Float4).Set(Gf.Vec4f(o, o, o, 0.0))
        surface.CreateInput("displacement", Sdf.ValueTypeNames.Float).ConnectToSource(
            height.GetOutput("r"))
        material.CreateDisplacementOutput().ConnectToSource(
            surface.CreateOutput("displacement", Sdf.ValueTypeNames.Token))
    return material


def _author_cracks(stage, path, pkg: AssetPackage, width: float):
    from pxr import Sdf, UsdGeom, Vt

    curves = UsdGeom.BasisCurves.Define(stage, path)
    points, uv, edges = pkg.cracks.curves()
    points = np.ascontiguousarray(np.asarray(points)[edges.reshape(-1)], np.float32)
    vp = Vt.Vec3fArray.FromNumpy(points)
    widths = Vt.FloatArray([float(width)])
    curves.CreateTypeAttr(UsdGeom.Tokens.linear)
    curves.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
    curves.CreatePointsAttr(vp)
    curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(edges), 2, np.int32)))
    curves.CreateWidthsAttr(widths)
    curves.SetWidthsInterpolation(UsdGeom.Tokens.constant)
    curves.CreateExtentAttr(UsdGeom.Curves.ComputeExtent(vp, widths))
    curves.CreatePurposeAttr(UsdGeom.Tokens.guide)
    UsdGeom.PrimvarsAPI(curves).CreatePrimvar(
        "st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex).Set(
        Vt.Vec2fArray.FromNumpy(_st(np.asarray(uv)[edges.reshape(-1)])))
    return curves


def _vt_value(value):
    """A JSON value as a USD custom-data value; what USD cannot hold becomes JSON text."""
    from pxr import Vt

    if isinstance(value, (bool, str, float)):
        return value
    if isinstance(value, int):
        return value if -(2 ** 63) <= value < 2 ** 63 else json.dumps(value)
    if isinstance(value, dict):
        return {str(k): _vt_value(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)) and value:
        if all(isinstance(v, str) for v in value):
            return Vt.StringArray(list(value))
        if all(isinstance(v, bool) for v in value):
            return Vt.BoolArray(list(value))
        if all(isinstance(v, int) and not isinstance(v, bool) for v in value):
            if all(-(2 ** 63) <= v < 2 ** 63 for v in value):
                return Vt.Int64Array(list(value))
        elif all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            return Vt.DoubleArray([float(v) for v in value])
    return json.dumps(value, sort_keys=True)


def _author_custom_data(root, pkg: AssetPackage, rel) -> None:
    from pxr import Sdf

    data = {
        "extras": _vt_value(dict(pkg.extras)),
        "dataMaps": {str(k): Sdf.AssetPath(rel(v)) for k, v in pkg.data_maps.items()},
    }
    root.SetCustomDataByKey("crackbake", data)


# --------------------------------------------------------------------------- layer files

def _export(layer, tmp: str, dest: Path) -> None:
    if not layer.Export(tmp):
        raise OSError(f"could not write USD layer {str(dest)!r}")


def _write_usdz(layer, files: list[Path], dest: Path) -> None:
    """Stage a ``.usdc`` layer and the textures in a temporary folder, package into a
    temporary file beside ``dest``, rename."""
    from pxr import Sdf, UsdUtils

    stamp = time.mktime((*USDZ_ENTRY_TIME, 0, 0, -1))  # local time, as the zip writer reads it
    with tempfile.TemporaryDirectory(prefix=f".{dest.stem}.", dir=dest.parent) as tmp:
        folder = Path(tmp)
        staged_layer = folder / (dest.stem + ".usdc")
        if not layer.Export(str(staged_layer)):
            raise OSError(f"could not write USD layer {str(staged_layer)!r}")
        staged = [staged_layer]
        for src in files:
            shutil.copyfile(src, folder / src.name)
            staged.append(folder / src.name)
        for f in staged:
            os.utime(f, (stamp, stamp))

        def package(tmp: str) -> None:
            # the staged layer is opened (and cached by Sdf) only for the call; packaging
            # reads its dependencies from the layer-relative asset paths
            if not UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(staged_layer)), tmp):
                raise OSError(f"could not package {str(dest)!r}")

        replace_via_temp(dest, package, keep_suffix=True)
