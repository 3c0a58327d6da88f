"""USD reader: the first mesh of a stage with its UsdPreviewSurface material, as triangle
corners (for the preview, :mod:`baker.app.preview`).

:func:`read_usd_mesh` opens a ``.usda`` / ``.usdc`` / ``.usdz`` / ``.usd`` stage and takes
its first ``UsdGeom.Mesh``: ``points``, ``faceVertexCounts`` / ``faceVertexIndices``
(polygons fan-triangulated, a left-handed mesh's winding reversed), ``normals`` /
``primvars:normals``, ``primvars:st`` (returned in
glTF's convention, ``v = 1 − t``), ``primvars:tangents`` with ``primvars:tangentSigns``,
each vertex, varying, faceVarying, uniform or constant, indexed or not, with the world
transform (which also turns a Z-up stage Y-up).  The bound material's
``UsdPreviewSurface`` inputs are returned as :class:`UsdInput`: either a constant or a
``UsdUVTexture`` (its file's bytes read through Ar, so textures inside a ``.usdz`` work,
the connected output channel, ``sourceColorSpace``, ``scale`` and ``bias``).

The only pxr importers are this module, :mod:`baker.formats.usd_write` and
:mod:`baker.formats.usd_validate`.  Problems raise :class:`UsdReadError` (a
``ValueError``) naming the file.

``extras`` are the crackbake metadata the writer stores on the stage's default prim
(``customData["crackbake"]["extras"]``: preset, seed, a tile's period and copies), as plain
Python values (arrays as lists); empty for a stage without them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

#: The UsdPreviewSurface inputs :func:`read_usd_mesh` reports.
SURFACE_INPUTS = ("diffuseColor", "normal", "occlusion", "roughness", "metallic")
_Z_UP_TO_Y_UP = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]], np.float64)


class UsdReadError(ValueError):
    """A USD stage that cannot be read; the message names the file."""


@dataclass(frozen=True)
class UsdTexture:
    """A ``UsdUVTexture`` feeding a surface input: the image file's ``data`` (bytes) and
    ``resolved`` path, the connected ``output`` (``"rgb"``, ``"r"``, …),
    ``colorspace`` (``sourceColorSpace``, ``"auto"`` when unset) and ``scale`` / ``bias``
    (4 floats, None when unset)."""

    data: bytes = field(repr=False)
    resolved: str
    output: str
    colorspace: str
    scale: tuple | None
    bias: tuple | None


@dataclass(frozen=True)
class UsdMesh:
    """Triangles of the stage's first mesh in its local space: ``points`` (N, 3) and
    ``corner_vertex`` (3T,) the point of each triangle corner; per corner ``normals``
    (3T, 3) or None when none are authored, ``uv`` (3T, 2) glTF
    convention (zeros without ``st``), ``tangents`` (3T, 4) with w = ±1 or None;
    ``world`` the 4×4 local-to-world transform (column convention) that also turns a
    Z-up stage Y-up; ``surface``: input name → :class:`UsdTexture` or a constant (None
    when unset), empty without a bound UsdPreviewSurface; ``extras`` the stage's crackbake
    metadata (module notes)."""

    points: np.ndarray
    corner_vertex: np.ndarray
    normals: np.ndarray | None
    uv: np.ndarray
    tangents: np.ndarray | None
    world: np.ndarray
    surface: dict = field(default_factory=dict)
    extras: dict = field(default_factory=dict)


def read_usd_mesh(path) -> UsdMesh:
    """Read the first mesh and its preview material (see the module notes)."""
    p = Path(path)
    try:
        from pxr import Usd, UsdGeom
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise UsdReadError(f"{p}: reading USD needs usd-core ({exc})") from exc
    try:
        stage = Usd.Stage.Open(str(p))
    except Exception as exc:  # noqa: BLE001 — pxr raises Tf errors of many kinds
        raise UsdReadError(f"{p}: cannot open the USD stage: {exc}") from exc
    if stage is None:
        raise UsdReadError(f"{p}: cannot open the USD stage")
    mesh = next((UsdGeom.Mesh(prim) for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh)),
                None)
    if mesh is None:
        raise UsdReadError(f"{p}: no UsdGeom.Mesh in the stage")
    t = Usd.TimeCode.Default()
    points, corner_vertex, nrm, uv, tan = _corners(p, mesh, t)
    world = np.asarray(UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(t), np.float64).T
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        world = _Z_UP_TO_Y_UP @ world
    return UsdMesh(points, corner_vertex, nrm, uv, tan, world, _surface(p, mesh),
                   _extras(stage))


def _extras(stage) -> dict:
    """The default prim's ``customData["crackbake"]["extras"]`` as plain values."""
    prim = stage.GetDefaultPrim()
    if not prim:
        return {}
    data = prim.GetCustomDataByKey("crackbake")
    extras = data.get("extras") if isinstance(data, dict) else None
    return _plain(extras) if isinstance(extras, dict) else {}


def _plain(value):
    """A custom-data value (dicts, Vt arrays, scalars) as plain Python."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (str, bytes, bool, int, float)):
        return value
    try:
        return [_plain(v) for v in value]
    except TypeError:
        return value


def _corners(p: Path, mesh, t):
    """Points, corner points, and per-corner normals, uv (glTF) and tangents of a
    UsdGeom.Mesh."""
    from pxr import UsdGeom

    points = mesh.GetPointsAttr().Get(t)
    counts = mesh.GetFaceVertexCountsAttr().Get(t)
    fvi = mesh.GetFaceVertexIndicesAttr().Get(t)
    if points is None or counts is None or fvi is None or len(points) == 0:
        raise UsdReadError(f"{p}: the mesh has no points or faces")
    pos = np.asarray(points, np.float64).reshape(-1, 3)
    counts = np.asarray(counts, np.int64)
    fvi = np.asarray(fvi, np.int64)
    if counts.sum() != len(fvi) or (len(fvi) and (fvi.min() < 0 or fvi.max() >= len(pos))):
        raise UsdReadError(f"{p}: inconsistent faceVertexCounts / faceVertexIndices")
    # fan-triangulate: corner = face-vertex index into fvi
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    corners = []
    for s0, c in zip(starts, counts):
        if c < 3:
            continue
        k = np.arange(1, c - 1)
        corners.append(np.column_stack([np.full(c - 2, s0), s0 + k, s0 + k + 1]))
    if not corners:
        raise UsdReadError(f"{p}: the mesh has no triangles")
    fv = np.concatenate(corners).reshape(-1)           # face-vertex index per corner
    if mesh.GetOrientationAttr().Get(t) == UsdGeom.Tokens.leftHanded:
        fv = fv.reshape(-1, 3)[:, [0, 2, 1]].reshape(-1)  # make the winding counter-clockwise
    corner_vertex = fvi[fv]
    face_of_fv = np.repeat(np.arange(len(counts)), counts)
    pv_api = UsdGeom.PrimvarsAPI(mesh.GetPrim())

    def gather(names, width):
        """A primvar (the first of ``names`` authored) per corner, or None."""
        for name in names:
            if name == "normals":
                attr = mesh.GetNormalsAttr()
                if not attr.HasAuthoredValue():
                    continue
                values, interp = attr.Get(t), mesh.GetNormalsInterpolation()
            else:
                pv = pv_api.GetPrimvar(name)
                if not pv or not pv.HasAuthoredValue():
                    continue
                values, interp = pv.ComputeFlattened(t), pv.GetInterpolation()
            if values is None or len(values) == 0:
                continue
            a = np.asarray(values, np.float64).reshape(len(values), -1)[:, :width]
            if interp in (UsdGeom.Tokens.vertex, UsdGeom.Tokens.varying) and len(a) >= len(pos):
                return a[corner_vertex]
            if interp == UsdGeom.Tokens.faceVarying and len(a) >= len(fvi):
                return a[fv]
            if interp == UsdGeom.Tokens.uniform and len(a) >= len(counts):
                return a[face_of_fv[fv]]
            if interp == UsdGeom.Tokens.constant:
                return np.repeat(a[:1], len(fv), axis=0)
            raise UsdReadError(f"{p}: primvar {name}: {len(a)} values do not fit "
                               f"{interp} interpolation")
        return None

    nrm = gather(("normals", "normals"), 3)
    st = gather(("st",), 2)
    uv = np.zeros((len(fv), 2)) if st is None else np.column_stack([st[:, 0], 1.0 - st[:, 1]])
    tan3 = gather(("tangents",), 3)
    tan = None
    if tan3 is not None:
        signs = gather(("tangentSigns",), 1)
        w = np.ones(len(fv)) if signs is None else np.where(signs[:, 0] < 0, -1.0, 1.0)
        tan = np.column_stack([tan3, w])
    return pos, corner_vertex, nrm, uv, tan


def _surface(p: Path, mesh) -> dict:
    """Input name → UsdTexture or constant of the bound UsdPreviewSurface ({} if none)."""
    from pxr import UsdShade

    material = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()[0]
    if not material:
        return {}
    surface = material.ComputeSurfaceSource()[0]
    if not surface or surface.GetIdAttr().Get() != "UsdPreviewSurface":
        return {}
    out = {}
    for name in SURFACE_INPUTS:
        inp = surface.GetInput(name)
        if not inp:
            out[name] = None
        elif inp.HasConnectedSource():
            src, out_name, _ = inp.GetConnectedSource()
            tex = UsdShade.Shader(src.GetPrim())
            out[name] = _texture(p, tex, str(out_name)) \
                if tex and tex.GetIdAttr().Get() == "UsdUVTexture" else None
        else:
            out[name] = inp.Get()
    return out


def _texture(p: Path, tex, output: str) -> UsdTexture:
    from pxr import Ar

    def value(name, default):
        inp = tex.GetInput(name)
        v = inp.Get() if inp else None
        return default if v is None else v

    asset_path = value("file", None)
    if asset_path is None:
        raise UsdReadError(f"{p}: {tex.GetPath()} has no file")
    resolved = asset_path.resolvedPath or ""
    if not resolved:
        raise UsdReadError(f"{p}: cannot resolve the texture {asset_path.path!r}")
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        raise UsdReadError(f"{p}: cannot open the texture {resolved}")
    scale, bias = value("scale", None), value("bias", None)
    return UsdTexture(bytes(asset.GetBuffer()), resolved, output,
                      str(value("sourceColorSpace", "auto")),
                      None if scale is None else tuple(float(x) for x in scale),
                      None if bias is None else tuple(float(x) for x in bias))
