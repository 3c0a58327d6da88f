"""Turntable preview of a baked asset: ``views`` lit renders side by side in one PNG.

:func:`render_preview` loads the first textured triangle mesh of a ``.glb`` / ``.gltf``
(parsed here with :mod:`json` + :mod:`struct`) or ``.usda`` / ``.usdc`` / ``.usdz`` (read with
``pxr``), draws it offscreen with moderngl on the baker's EGL context
(:func:`baker.raster.gl_context`) from ``views`` azimuths and writes the strip
(``size`` high, ``size * views`` wide) with :func:`baker.textures.write_png8` as sRGB.

What is read
------------
* **glTF**: the first ``TRIANGLES`` primitive of the first mesh node reached from the
  scene's root nodes (node ``matrix`` or TRS composed down the hierarchy, so a Z-up asset's
  −90° X rotation applies), ``POSITION``, ``NORMAL`` (computed from the faces if absent),
  ``TANGENT`` (normal mapping is off without it), ``TEXCOORD_0`` and the
  metallic-roughness material: ``baseColorTexture`` × ``baseColorFactor`` (sRGB),
  ``normalTexture`` (its ``scale``; ``extras.crackbake.normal_green_down`` flips green),
  ``occlusionTexture`` (R, ``strength``) and ``metallicRoughnessTexture`` (G, B) ×
  factors.  Images come from bufferViews (``.glb``) or from URIs relative to the file
  (``data:`` URIs too) and are decoded with OpenImageIO through a temporary file.  The
  ``LINES`` crack mesh is not drawn: the cracks are already in the textures.
* **USD**: the first ``UsdGeom.Mesh`` of the stage (world transform applied; a Z-up stage
  is turned Y-up), ``points``, ``faceVertexCounts`` / ``faceVertexIndices`` (polygons
  fan-triangulated), ``normals`` / ``primvars:normals``, ``primvars:st`` (``v = 1 − t``),
  ``primvars:tangents`` with ``primvars:tangentSigns``, each vertex, varying, faceVarying
  or constant, indexed or not.  The bound material's ``UsdPreviewSurface``:
  ``diffuseColor``, ``normal`` (the texture's ``scale`` / ``bias``), ``occlusion``,
  ``roughness`` and ``metallic``, each from a ``UsdUVTexture`` ``file`` (its channel
  output) or a constant.  Textures inside a ``.usdz`` are read through Ar.

Rendering
---------
Shading is in linear light: the base colour texture is sampled through an
``SRGB8_ALPHA8`` texture (decoded by the GL, mipmaps built in linear), the normal is
``TBN · n`` with ``B = cross(N, T) · w``, then a camera-attached directional key light
(upper left), a weaker fill (right, below) and an ambient term scaled by occlusion, plus a
Blinn-Phong specular whose exponent and strength fall with roughness (F0 = 0.04, mixed to
the base colour by ``metallic``).  The camera frames the bounding sphere (30° vertical
field of view, 15° elevation) at azimuths ``30° + 360° k / views`` about +Y.  Each view is
drawn with 4× MSAA (when the GL offers it) at 2× the output size into a float32 target,
box-filtered 2 × 2, clamped, sRGB-encoded on the CPU and quantised by ``write_png8``.
The background is the constant :data:`BACKGROUND` (linear).

Determinism: the same file gives the same PNG bytes (the GL draws the same primitives in
the same order; no time or randomness enters).

Errors: :class:`PreviewError` (a :class:`ValueError`) names the file for a missing,
unreadable or unsupported file; :class:`baker.raster.EGLUnavailable` propagates when no GL
context can be made.
"""

from __future__ import annotations

import base64
import json
import math
import os
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np

from baker.textures import read_image, write_png8

#: Background colour, linear RGB.
BACKGROUND = (0.045, 0.047, 0.052)
#: Supersampling factor per axis on top of MSAA.
SUPERSAMPLE = 2
#: MSAA samples requested (fewer when the GL offers fewer).
MSAA_SAMPLES = 4
#: Camera: vertical field of view and elevation, degrees; azimuth of the first view.
FOV_DEG = 30.0
ELEVATION_DEG = 15.0
FIRST_AZIMUTH_DEG = 30.0

GLTF_SUFFIXES = (".glb", ".gltf")
USD_SUFFIXES = (".usda", ".usdc", ".usdz", ".usd")

_GL_SRGB8_ALPHA8 = 0x8C43
_GLB_MAGIC = 0x46546C67
_CHUNK_JSON = 0x4E4F534A
_CHUNK_BIN = 0x004E4942
_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
               5125: np.uint32, 5126: np.float32}
_NORMALISE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


class PreviewError(ValueError):
    """The file cannot be previewed (missing, unreadable or unsupported); names the file."""


@dataclass
class _Texture:
    """An RGBA uint8 image (H, W, 4) plus how to read it."""

    pixels: np.ndarray
    srgb: bool = False


@dataclass
class _Scene:
    """Triangle soup (3 corners per face, float32) and material, ready to draw."""

    positions: np.ndarray                   # (3F, 3)
    normals: np.ndarray                     # (3F, 3)
    tangents: np.ndarray | None             # (3F, 4), w = ±1
    uv: np.ndarray                          # (3F, 2), (0, 0) = first image row
    base: _Texture | None = None
    normal: _Texture | None = None
    occlusion: _Texture | None = None
    rough: _Texture | None = None           # roughness and metal texture
    base_factor: tuple = (1.0, 1.0, 1.0)
    normal_scale: tuple = (2.0, 2.0, 2.0)   # n = tex · scale + bias
    normal_bias: tuple = (-1.0, -1.0, -1.0)
    occlusion_channel: int = 0
    occlusion_strength: float = 1.0
    rough_channel: int = 1
    metal_channel: int = 2
    roughness_factor: float = 1.0
    metallic_factor: float = 1.0
    metal_from_texture: bool = True
    extras: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- public API


def render_preview(path, out_png, *, size: int = 512, views: int = 4) -> Path:
    """Render a baked asset from ``views`` azimuths side by side into one sRGB PNG.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.glb``, ``.gltf``, ``.usda``, ``.usdc`` or ``.usdz`` asset.
    out_png : str or os.PathLike
        Destination PNG; its folder must exist.
    size : int
        Edge of one view in pixels (16 … the GL's largest renderbuffer / 2).
    views : int
        Number of views (≥ 1); the image is ``size`` high and ``size * views`` wide.

    Returns
    -------
    pathlib.Path
        ``out_png``.

    Raises
    ------
    PreviewError
        When the asset is missing, unreadable or unsupported (the message names it).
    ValueError
        For a bad ``size`` or ``views``.
    baker.raster.EGLUnavailable
        When no headless OpenGL context can be created.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 16:
        raise ValueError(f"size: expected an integer ≥ 16, got {size!r}")
    if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views < 1:
        raise ValueError(f"views: expected an integer ≥ 1, got {views!r}")
    src = Path(path)
    scene = load_scene(src)
    linear = render_views(scene, int(size), int(views))
    out = Path(out_png)
    write_png8(out, encode_srgb(linear), "sRGB")
    return out


def load_scene(path) -> _Scene:
    """Read the mesh and material of ``path`` (see the module docstring)."""
    p = Path(path)
    if not p.is_file():
        raise PreviewError(f"{p}: no such file")
    suffix = p.suffix.lower()
    try:
        if suffix in GLTF_SUFFIXES:
            scene = _load_gltf(p)
        elif suffix in USD_SUFFIXES:
            scene = _load_usd(p)
        else:
            raise PreviewError(f"{p}: unsupported file type {suffix or '(none)'!r}; expected "
                               f"one of {', '.join(GLTF_SUFFIXES + USD_SUFFIXES)}")
    except PreviewError:
        raise
    except Exception as exc:   # malformed JSON, truncated buffers, bad USD layers, ...
        raise PreviewError(f"{p}: cannot read the asset: {type(exc).__name__}: {exc}") from exc
    _check_scene(p, scene)
    return scene


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear values → sRGB-encoded floats in [0, 1] (IEC 61966-2-1), float64."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


# --------------------------------------------------------------------------- helpers


def _image_from_bytes(data: bytes, hint: str) -> np.ndarray:
    """Decode PNG/JPEG/... bytes with OpenImageIO through a temporary file."""
    ext = ".jpg" if data[:3] == b"\xff\xd8\xff" else ".png" if data[:8] == b"\x89PNG\r\n\x1a\n" \
        else (Path(hint).suffix or ".img")
    fd, name = tempfile.mkstemp(suffix=ext, prefix="crackbake_preview_")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        pixels, _ = read_image(name)
    except OSError as exc:
        raise PreviewError(f"cannot decode the image {hint}: {exc}") from exc
    finally:
        os.unlink(name)
    return pixels


def _rgba8(pixels: np.ndarray) -> np.ndarray:
    """(H, W, C) floats in [0, 1] → (H, W, 4) uint8 (grey replicated, alpha 1 added)."""
    a = np.asarray(pixels, np.float32)
    c = a.shape[2]
    if c == 1:
        a = np.concatenate([a, a, a, np.ones_like(a)], axis=2)
    elif c == 2:
        a = np.concatenate([a[..., :1]] * 3 + [a[..., 1:2]], axis=2)
    elif c == 3:
        a = np.concatenate([a, np.ones_like(a[..., :1])], axis=2)
    else:
        a = a[..., :4]
    return np.ascontiguousarray(np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8))


def _vertex_normals(pos: np.ndarray, tris: np.ndarray) -> np.ndarray:
    fn = np.cross(pos[tris[:, 1]] - pos[tris[:, 0]], pos[tris[:, 2]] - pos[tris[:, 0]])
    n = np.zeros_like(pos)
    for k in range(3):
        np.add.at(n, tris[:, k], fn)
    return n


def _unit(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, np.float64)
    length = np.linalg.norm(a, axis=1, keepdims=True)
    return np.where(length > 1e-20, a / np.maximum(length, 1e-20), np.array([0.0, 0.0, 1.0]))


def _transform(scene_pos, normals, tangents, m4: np.ndarray):
    """Apply a column-convention 4×4 transform to positions, normals and tangents."""
    m3 = m4[:3, :3]
    pos = scene_pos @ m3.T + m4[:3, 3]
    det = np.linalg.det(m3)
    if abs(det) < 1e-300:
        raise PreviewError("degenerate (singular) mesh transform")
    nrm = _unit(normals @ np.linalg.inv(m3))          # (M⁻¹)ᵀ n, row-wise
    tan = None
    if tangents is not None:
        tan = np.column_stack([_unit(tangents[:, :3] @ m3.T),
                               tangents[:, 3] * (1.0 if det > 0 else -1.0)])
    return pos, nrm, tan


def _check_scene(p: Path, s: _Scene) -> None:
    if len(s.positions) < 3:
        raise PreviewError(f"{p}: the mesh has no triangles")
    for name in ("positions", "normals", "uv"):
        if not np.all(np.isfinite(getattr(s, name))):
            raise PreviewError(f"{p}: non-finite {name}")


# --------------------------------------------------------------------------- glTF


def _parse_glb(data: bytes, p: Path) -> tuple[dict, bytes | None]:
    if len(data) < 20:
        raise PreviewError(f"{p}: not a GLB file (too short)")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC:
        raise PreviewError(f"{p}: not a GLB file (bad magic)")
    if version != 2:
        raise PreviewError(f"{p}: GLB version {version}, only 2 is supported")
    if length > len(data):
        raise PreviewError(f"{p}: truncated GLB ({len(data)} of {length} bytes)")
    doc, binary, offset = None, None, 12
    while offset + 8 <= length:
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        body = data[offset + 8: offset + 8 + chunk_len]
        if len(body) != chunk_len:
            raise PreviewError(f"{p}: truncated GLB chunk")
        if chunk_type == _CHUNK_JSON and doc is None:
            doc = json.loads(body.decode("utf-8"))
        elif chunk_type == _CHUNK_BIN and binary is None:
            binary = bytes(body)
        offset += 8 + ((chunk_len + 3) & ~3)
    if doc is None:
        raise PreviewError(f"{p}: GLB without a JSON chunk")
    return doc, binary


def _read_uri(uri: str, base: Path) -> bytes:
    if uri.startswith("data:"):
        head, _, payload = uri.partition(",")
        return base64.b64decode(payload) if head.endswith(";base64") else unquote(payload).encode()
    target = base / unquote(uri)
    try:
        return target.read_bytes()
    except OSError as exc:
        raise PreviewError(f"cannot read {target}: {exc}") from exc


class _GltfReader:
    def __init__(self, doc: dict, binary: bytes | None, base: Path) -> None:
        self.doc, self.base = doc, base
        self._buffers: dict[int, bytes] = {}
        self._binary = binary

    def buffer(self, i: int) -> bytes:
        if i not in self._buffers:
            b = self.doc["buffers"][i]
            if "uri" in b:
                self._buffers[i] = _read_uri(b["uri"], self.base)
            elif i == 0 and self._binary is not None:
                self._buffers[i] = self._binary
            else:
                raise PreviewError(f"buffer {i} has no data")
        return self._buffers[i]

    def view_bytes(self, i: int) -> tuple[bytes, int, int | None]:
        v = self.doc["bufferViews"][i]
        buf = self.buffer(v["buffer"])
        start, n = int(v.get("byteOffset", 0)), int(v["byteLength"])
        if start + n > len(buf):
            raise PreviewError(f"bufferView {i} runs past its buffer")
        return buf, start, v.get("byteStride")

    def accessor(self, i: int) -> np.ndarray:
        a = self.doc["accessors"][i]
        if "sparse" in a:
            raise PreviewError(f"sparse accessor {i} is not supported")
        dtype = np.dtype(_COMPONENTS[a["componentType"]]).newbyteorder("<")
        ncomp, count = _TYPE_SIZE[a["type"]], int(a["count"])
        if "bufferView" not in a:
            out = np.zeros((count, ncomp), np.float64)
        else:
            buf, start, stride = self.view_bytes(a["bufferView"])
            start += int(a.get("byteOffset", 0))
            elem = dtype.itemsize * ncomp
            stride = int(stride or elem)
            need = start + stride * (count - 1) + elem if count else start
            if need > len(buf):
                raise PreviewError(f"accessor {i} runs past its buffer")
            raw = np.frombuffer(buf, np.uint8, count=need - start, offset=start) if count \
                else np.zeros(0, np.uint8)
            if count:
                rows = np.lib.stride_tricks.as_strided(raw, (count, elem), (stride, 1))
                out = np.ascontiguousarray(rows).view(dtype).reshape(count, ncomp)
            else:
                out = np.zeros((0, ncomp), dtype)
            out = out.astype(np.float64) if dtype.kind == "f" else out
            if a.get("normalized") and a["componentType"] in _NORMALISE:
                out = np.maximum(out.astype(np.float64) / _NORMALISE[a["componentType"]], -1.0)
        return out

    def image(self, tex_index: int) -> np.ndarray:
        tex = self.doc["textures"][tex_index]
        src = tex.get("source")
        if src is None:
            raise PreviewError(f"texture {tex_index} has no source image")
        img = self.doc["images"][src]
        if "bufferView" in img:
            buf, start, _ = self.view_bytes(img["bufferView"])
            n = int(self.doc["bufferViews"][img["bufferView"]]["byteLength"])
            data, hint = buf[start:start + n], img.get("name", f"image {src}")
        elif "uri" in img:
            data, hint = _read_uri(img["uri"], self.base), img["uri"]
        else:
            raise PreviewError(f"image {src} has neither bufferView nor uri")
        return _image_from_bytes(data, hint)


def _node_matrix(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.asarray(node["matrix"], np.float64).reshape(4, 4).T   # column-major
    t = np.asarray(node.get("translation", (0, 0, 0)), np.float64)
    x, y, z, w = np.asarray(node.get("rotation", (0, 0, 0, 1)), np.float64)
    s = np.asarray(node.get("scale", (1, 1, 1)), np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * s[None, :]
    m[:3, 3] = t
    return m


def _find_mesh(doc: dict) -> tuple[int, int, np.ndarray]:
    """(mesh index, primitive index, world matrix) of the first triangle primitive."""
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes", [])
    if scenes:
        roots = scenes[int(doc.get("scene", 0))].get("nodes", [])
    else:
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    stack = [(i, np.eye(4), 0) for i in reversed(roots)]
    while stack:
        i, parent, depth = stack.pop()
        if depth > 64:
            raise PreviewError("node hierarchy too deep (cycle?)")
        node = nodes[i]
        world = parent @ _node_matrix(node)
        if "mesh" in node:
            for k, prim in enumerate(doc["meshes"][node["mesh"]]["primitives"]):
                if prim.get("mode", 4) == 4 and "POSITION" in prim.get("attributes", {}):
                    return node["mesh"], k, world
        stack.extend((c, world, depth + 1) for c in reversed(node.get("children", [])))
    for m, mesh in enumerate(doc.get("meshes", [])):   # meshes without nodes
        for k, prim in enumerate(mesh["primitives"]):
            if prim.get("mode", 4) == 4 and "POSITION" in prim.get("attributes", {}):
                return m, k, np.eye(4)
    raise PreviewError("no TRIANGLES mesh primitive")


def _load_gltf(p: Path) -> _Scene:
    data = p.read_bytes()
    if p.suffix.lower() == ".glb" or data[:4] == b"glTF":
        doc, binary = _parse_glb(data, p)
    else:
        try:
            doc = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise PreviewError(f"{p}: not a glTF JSON file: {exc}") from exc
        binary = None
    if not isinstance(doc, dict) or "asset" not in doc:
        raise PreviewError(f"{p}: not a glTF document (no 'asset')")
    r = _GltfReader(doc, binary, p.parent)
    mesh_i, prim_i, world = _find_mesh(doc)
    prim = doc["meshes"][mesh_i]["primitives"][prim_i]
    attrs = prim["attributes"]
    pos = r.accessor(attrs["POSITION"]).astype(np.float64)[:, :3]
    nv = len(pos)
    if "indices" in prim:
        idx = r.accessor(prim["indices"]).astype(np.int64).reshape(-1)
    else:
        idx = np.arange(nv, dtype=np.int64)
    idx = idx[: len(idx) // 3 * 3]
    if len(idx) and (idx.min() < 0 or idx.max() >= nv):
        raise PreviewError(f"{p}: indices out of range")
    tris = idx.reshape(-1, 3)
    nrm = r.accessor(attrs["NORMAL"])[:, :3] if "NORMAL" in attrs else _vertex_normals(pos, tris)
    tan = r.accessor(attrs["TANGENT"])[:, :4].astype(np.float64) if "TANGENT" in attrs else None
    if tan is not None:
        tan[:, 3] = np.where(tan[:, 3] < 0, -1.0, 1.0)
    uv = r.accessor(attrs["TEXCOORD_0"])[:, :2] if "TEXCOORD_0" in attrs else np.zeros((nv, 2))
    pos, nrm, tan = _transform(pos, nrm, tan, world)

    s = _Scene(positions=pos[idx], normals=nrm[idx], tangents=None if tan is None else tan[idx],
               uv=np.asarray(uv, np.float64)[idx])
    mat_i = prim.get("material")
    if mat_i is not None:
        mat = doc["materials"][mat_i]
        pbr = mat.get("pbrMetallicRoughness", {})
        f = pbr.get("baseColorFactor", (1.0, 1.0, 1.0, 1.0))
        s.base_factor = tuple(float(v) for v in f[:3])
        s.metallic_factor = float(pbr.get("metallicFactor", 1.0))
        s.roughness_factor = float(pbr.get("roughnessFactor", 1.0))
        if "baseColorTexture" in pbr:
            s.base = _Texture(_rgba8(r.image(pbr["baseColorTexture"]["index"])), srgb=True)
        if "metallicRoughnessTexture" in pbr:
            s.rough = _Texture(_rgba8(r.image(pbr["metallicRoughnessTexture"]["index"])))
        if "occlusionTexture" in mat:
            occ = mat["occlusionTexture"]
            s.occlusion_strength = float(occ.get("strength", 1.0))
            if s.rough is not None and "metallicRoughnessTexture" in pbr and \
                    doc["textures"][occ["index"]].get("source") == \
                    doc["textures"][pbr["metallicRoughnessTexture"]["index"]].get("source"):
                s.occlusion = s.rough                     # the shared ORM image
            else:
                s.occlusion = _Texture(_rgba8(r.image(occ["index"])))
        if "normalTexture" in mat and tan is not None:
            nt = mat["normalTexture"]
            k = float(nt.get("scale", 1.0))
            down = bool((nt.get("extras", {}).get("crackbake", {}) or {}).get(
                "normal_green_down", False))
            g = -1.0 if down else 1.0
            s.normal = _Texture(_rgba8(r.image(nt["index"])))
            s.normal_scale = (2.0 * k, 2.0 * k * g, 2.0)
            s.normal_bias = (-k, -k * g, -1.0)
    return s


# --------------------------------------------------------------------------- USD


def _usd_texture_bytes(asset_path) -> tuple[bytes, str]:
    from pxr import Ar

    resolved = asset_path.resolvedPath or ""
    if not resolved:
        raise PreviewError(f"cannot resolve the texture {asset_path.path!r}")
    asset = Ar.GetResolver().OpenAsset(Ar.ResolvedPath(resolved))
    if asset is None:
        raise PreviewError(f"cannot open the texture {resolved}")
    return bytes(asset.GetBuffer()), resolved


def _usd_input_source(shader, name: str):
    """(UsdUVTexture shader, output name) connected to ``name``, or (None, constant value)."""
    from pxr import UsdShade

    inp = shader.GetInput(name)
    if not inp:
        return None, None
    if inp.HasConnectedSource():
        src, out_name, _ = inp.GetConnectedSource()
        tex = UsdShade.Shader(src.GetPrim())
        if tex and tex.GetIdAttr().Get() == "UsdUVTexture":
            return tex, str(out_name)
        return None, None
    return None, inp.Get()


def _usd_tex_input(tex, name: str, default):
    inp = tex.GetInput(name)
    v = inp.Get() if inp else None
    return default if v is None else v


def _load_usd(p: Path) -> _Scene:
    try:
        from pxr import Usd, UsdGeom, UsdShade
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise PreviewError(f"{p}: reading USD needs usd-core ({exc})") from exc
    try:
        stage = Usd.Stage.Open(str(p))
    except Exception as exc:
        raise PreviewError(f"{p}: cannot open the USD stage: {exc}") from exc
    if stage is None:
        raise PreviewError(f"{p}: cannot open the USD stage")
    mesh = next((UsdGeom.Mesh(prim) for prim in stage.Traverse() if prim.IsA(UsdGeom.Mesh)), None)
    if mesh is None:
        raise PreviewError(f"{p}: no UsdGeom.Mesh in the stage")
    t = Usd.TimeCode.Default()
    points = mesh.GetPointsAttr().Get(t)
    counts = mesh.GetFaceVertexCountsAttr().Get(t)
    fvi = mesh.GetFaceVertexIndicesAttr().Get(t)
    if points is None or counts is None or fvi is None or len(points) == 0:
        raise PreviewError(f"{p}: the mesh has no points or faces")
    pos = np.asarray(points, np.float64).reshape(-1, 3)
    counts = np.asarray(counts, np.int64)
    fvi = np.asarray(fvi, np.int64)
    if counts.sum() != len(fvi) or (len(fvi) and (fvi.min() < 0 or fvi.max() >= len(pos))):
        raise PreviewError(f"{p}: inconsistent faceVertexCounts / faceVertexIndices")
    # fan-triangulate: corner = face-vertex index into fvi
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    corners = []
    for s0, c in zip(starts, counts):
        if c < 3:
            continue
        k = np.arange(1, c - 1)
        corners.append(np.column_stack([np.full(c - 2, s0), s0 + k, s0 + k + 1]))
    if not corners:
        raise PreviewError(f"{p}: the mesh has no triangles")
    fv = np.concatenate(corners).reshape(-1)           # face-vertex index per corner
    corner_vertex = fvi[fv]
    left_handed = mesh.GetOrientationAttr().Get(t) == UsdGeom.Tokens.leftHanded
    if left_handed:                                    # make the winding counter-clockwise
        fv = fv.reshape(-1, 3)[:, [0, 2, 1]].reshape(-1)
        corner_vertex = fvi[fv]
    face_of_fv = np.repeat(np.arange(len(counts)), counts)

    # corner arrays indexed through face-vertex ids for faceVarying data
    def gather(names, width):
        from pxr import UsdGeom as G
        pv_api = G.PrimvarsAPI(mesh.GetPrim())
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
            if interp in (G.Tokens.vertex, G.Tokens.varying) and len(a) >= len(pos):
                return a[corner_vertex]
            if interp == G.Tokens.faceVarying and len(a) >= len(fvi):
                return a[fv]
            if interp == G.Tokens.uniform and len(a) >= len(counts):
                return a[face_of_fv[fv]]
            if interp == G.Tokens.constant:
                return np.repeat(a[:1], len(fv), axis=0)
            raise PreviewError(f"{p}: primvar {name}: {len(a)} values do not fit "
                               f"{interp} interpolation")
        return None

    cpos = pos[corner_vertex]
    nrm = gather(("normals", "normals"), 3)
    if nrm is None:
        nrm = _vertex_normals(pos, corner_vertex.reshape(-1, 3))[corner_vertex]
    st = gather(("st",), 2)
    uv = np.zeros((len(fv), 2)) if st is None else np.column_stack([st[:, 0], 1.0 - st[:, 1]])
    tan3 = gather(("tangents",), 3)
    tan = None
    if tan3 is not None:
        signs = gather(("tangentSigns",), 1)
        w = np.ones(len(fv)) if signs is None else np.where(signs[:, 0] < 0, -1.0, 1.0)
        tan = np.column_stack([tan3, w])

    world = np.asarray(UsdGeom.Xformable(mesh).ComputeLocalToWorldTransform(t), np.float64).T
    if UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.z:
        world = np.array([[1, 0, 0, 0], [0, 0, 1, 0], [0, -1, 0, 0], [0, 0, 0, 1]],
                         np.float64) @ world
    cpos, nrm, tan = _transform(cpos, nrm, tan, world)
    s = _Scene(positions=cpos, normals=nrm, tangents=tan, uv=uv)

    material = UsdShade.MaterialBindingAPI(mesh.GetPrim()).ComputeBoundMaterial()[0]
    if not material:
        return s
    surface = material.ComputeSurfaceSource()[0]
    if not surface or surface.GetIdAttr().Get() != "UsdPreviewSurface":
        return s
    channels = {"r": 0, "g": 1, "b": 2, "a": 3, "rgb": 0}
    images: dict[str, np.ndarray] = {}

    def load(tex) -> tuple[np.ndarray, str]:
        asset = _usd_tex_input(tex, "file", None)
        if asset is None:
            raise PreviewError(f"{p}: {tex.GetPath()} has no file")
        data, resolved = _usd_texture_bytes(asset)
        if resolved not in images:
            images[resolved] = _rgba8(_image_from_bytes(data, resolved))
        return images[resolved], resolved

    tex, v = _usd_input_source(surface, "diffuseColor")
    if tex is not None:
        img, _ = load(tex)
        cs = str(_usd_tex_input(tex, "sourceColorSpace", "auto"))
        sc = _usd_tex_input(tex, "scale", (1.0, 1.0, 1.0, 1.0))
        s.base = _Texture(img, srgb=cs != "raw")
        s.base_factor = tuple(float(x) for x in tuple(sc)[:3])
    elif v is not None:
        s.base_factor = tuple(float(x) for x in tuple(v)[:3])
    else:
        s.base_factor = (0.18, 0.18, 0.18)

    tex, _ = _usd_input_source(surface, "normal")
    if tex is not None and tan is not None:
        img, _ = load(tex)
        s.normal = _Texture(img)
        s.normal_scale = tuple(float(x) for x in tuple(_usd_tex_input(
            tex, "scale", (2.0, 2.0, 2.0, 1.0)))[:3])
        s.normal_bias = tuple(float(x) for x in tuple(_usd_tex_input(
            tex, "bias", (-1.0, -1.0, -1.0, 0.0)))[:3])

    tex, v = _usd_input_source(surface, "occlusion")   # v: the output name when connected
    if tex is not None:
        img, _ = load(tex)
        s.occlusion = _Texture(img)
        s.occlusion_channel = channels.get(v, 0)

    rough_tex, rv = _usd_input_source(surface, "roughness")
    metal_tex, mv = _usd_input_source(surface, "metallic")
    if rough_tex is not None:
        img, key = load(rough_tex)
        s.rough = _Texture(img)
        s.rough_channel = channels.get(rv, 1)
        if metal_tex is not None and load(metal_tex)[1] == key:
            s.metal_channel = channels.get(mv, 2)
        else:
            s.metal_from_texture = False
            s.metallic_factor = float(mv) if mv is not None else 0.0
    else:
        s.roughness_factor = float(rv) if rv is not None else 0.5
        s.metal_from_texture = False
        s.metallic_factor = float(mv) if mv is not None else 0.0
    return s


# --------------------------------------------------------------------------- rendering

_VERTEX_SHADER = """
#version 330
uniform mat4 u_view_proj;
in vec3 in_pos;
in vec3 in_nrm;
in vec4 in_tan;
in vec2 in_uv;
out vec3 v_pos;
out vec3 v_nrm;
out vec4 v_tan;
out vec2 v_uv;
void main() {
    v_pos = in_pos;
    v_nrm = in_nrm;
    v_tan = in_tan;
    v_uv = in_uv;
    gl_Position = u_view_proj * vec4(in_pos, 1.0);
}
"""

_FRAGMENT_SHADER = """
#version 330
uniform sampler2D u_base;
uniform sampler2D u_normal;
uniform sampler2D u_occ;
uniform sampler2D u_rough;
uniform vec3 u_base_factor;
uniform vec3 u_nscale;
uniform vec3 u_nbias;
uniform int u_use_normal;
uniform int u_occ_ch;
uniform float u_occ_strength;
uniform int u_rough_ch;
uniform int u_metal_ch;
uniform int u_metal_tex;
uniform float u_rough_factor;
uniform float u_metal_factor;
uniform vec3 u_eye;
uniform vec3 u_key_dir;
uniform vec3 u_fill_dir;
in vec3 v_pos;
in vec3 v_nrm;
in vec4 v_tan;
in vec2 v_uv;
out vec4 f_color;

void main() {
    vec3 n = normalize(v_nrm);
    vec3 t = v_tan.xyz - n * dot(n, v_tan.xyz);
    float w = v_tan.w < 0.0 ? -1.0 : 1.0;
    if (!gl_FrontFacing) { n = -n; }
    if (u_use_normal != 0 && dot(t, t) > 1e-12) {
        t = normalize(t);
        vec3 b = cross(normalize(v_nrm), t) * w;
        vec3 ts = texture(u_normal, v_uv).rgb * u_nscale + u_nbias;
        vec3 nn = t * ts.x + b * ts.y + normalize(v_nrm) * ts.z;
        if (dot(nn, nn) > 1e-12) {
            n = normalize(nn);
            if (!gl_FrontFacing) { n = -n; }
        }
    }
    vec3 base = texture(u_base, v_uv).rgb * u_base_factor;     // linear (sRGB texture)
    vec4 rm = texture(u_rough, v_uv);
    float rough = clamp(rm[u_rough_ch] * u_rough_factor, 0.03, 1.0);
    float metal = clamp((u_metal_tex != 0 ? rm[u_metal_ch] : 1.0) * u_metal_factor, 0.0, 1.0);
    float occ_tex = texture(u_occ, v_uv)[u_occ_ch];
    float occ = 1.0 + u_occ_strength * (occ_tex - 1.0);

    vec3 v = normalize(u_eye - v_pos);
    vec3 diffuse_color = base * (1.0 - metal);
    vec3 f0 = mix(vec3(0.04), base, metal);
    float a2 = rough * rough * rough * rough;
    float shininess = clamp(2.0 / max(a2, 1e-4) - 2.0, 1.0, 4096.0);
    float spec_norm = (shininess + 8.0) / (8.0 * 3.14159265);

    vec3 color = vec3(0.0);
    vec3 dirs[2] = vec3[2](u_key_dir, u_fill_dir);
    float power[2] = float[2](2.6, 0.7);
    for (int i = 0; i < 2; ++i) {
        vec3 l = dirs[i];
        float nl = max(dot(n, l), 0.0);
        vec3 h = normalize(l + v);
        float nh = max(dot(n, h), 0.0);
        float spec = spec_norm * pow(nh, shininess) * (1.0 - 0.7 * rough);
        color += power[i] * nl * (diffuse_color / 3.14159265 * 3.14159265 * 0.32
                                  + f0 * min(spec, 50.0) * 0.25);
    }
    color += 0.22 * occ * (diffuse_color + 0.5 * f0);
    color *= mix(1.0, occ, 0.6);    // occlusion darkens direct light a little too
    f_color = vec4(color, 1.0);
}
"""


def _look_at(eye, target, up):
    f = target - eye
    f = f / np.linalg.norm(f)
    s = np.cross(f, up)
    s = s / np.linalg.norm(s)
    u = np.cross(s, f)
    m = np.eye(4)
    m[0, :3], m[1, :3], m[2, :3] = s, u, -f
    m[:3, 3] = -m[:3, :3] @ eye
    return m


def _perspective(fovy_deg, aspect, near, far):
    f = 1.0 / math.tan(math.radians(fovy_deg) / 2.0)
    m = np.zeros((4, 4))
    m[0, 0], m[1, 1] = f / aspect, f
    m[2, 2] = (far + near) / (near - far)
    m[2, 3] = 2.0 * far * near / (near - far)
    m[3, 2] = -1.0
    return m


def _bounding_sphere(pos: np.ndarray) -> tuple[np.ndarray, float]:
    centre = 0.5 * (pos.min(axis=0) + pos.max(axis=0))
    radius = float(np.max(np.linalg.norm(pos - centre, axis=1)))
    return centre, max(radius, 1e-9)


def _upload(ctx, tex: _Texture | None, fallback) -> object:
    import moderngl

    if tex is None:
        px = np.array([[fallback]], np.uint8)
        srgb = False
    else:
        px, srgb = tex.pixels, tex.srgb
    h, w = px.shape[:2]
    limit = int(ctx.info.get("GL_MAX_TEXTURE_SIZE", 16384))
    step = 1
    while max(h, w) // step > limit:
        step *= 2
    px = np.ascontiguousarray(px[::step, ::step])
    h, w = px.shape[:2]
    kwargs = {"internal_format": _GL_SRGB8_ALPHA8} if srgb else {}
    t = ctx.texture((w, h), 4, px.tobytes(), dtype="f1", **kwargs)
    t.repeat_x = t.repeat_y = True
    t.build_mipmaps()
    t.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    t.anisotropy = 8.0   # moderngl clamps to the GL's maximum
    return t


def render_views(scene: _Scene, size: int, views: int) -> np.ndarray:
    """Linear RGB (size, size · views, 3) float64 of ``scene`` from ``views`` azimuths."""
    import moderngl

    from baker.raster import gl_context

    ctx = gl_context()
    max_rb = int(ctx.info.get("GL_MAX_RENDERBUFFER_SIZE", 16384))
    ss = SUPERSAMPLE if size * SUPERSAMPLE <= max_rb else 1
    if size * ss > max_rb:
        raise ValueError(f"size: {size} exceeds the GL's renderbuffer limit {max_rb}")
    samples = min(MSAA_SAMPLES, int(ctx.max_samples))
    samples = samples if samples >= 2 else 0
    side = size * ss

    n = len(scene.positions)
    tangents = scene.tangents if scene.tangents is not None else np.zeros((n, 4))
    data = np.ascontiguousarray(np.hstack([
        scene.positions, _unit(scene.normals), tangents, scene.uv]).astype(np.float32))
    resources = []

    def keep(obj):
        resources.append(obj)
        return obj

    try:
        prog = keep(ctx.program(vertex_shader=_VERTEX_SHADER, fragment_shader=_FRAGMENT_SHADER))
        vbo = keep(ctx.buffer(data.tobytes()))
        vao = keep(ctx.vertex_array(prog, [(vbo, "3f 3f 4f 2f", "in_pos", "in_nrm", "in_tan",
                                            "in_uv")]))
        textures = {
            "u_base": keep(_upload(ctx, scene.base, (255, 255, 255, 255))),
            "u_normal": keep(_upload(ctx, scene.normal, (128, 128, 255, 255))),
            "u_occ": keep(_upload(ctx, scene.occlusion, (255, 255, 255, 255))),
            "u_rough": keep(_upload(ctx, scene.rough, (255, 255, 255, 255))),
        }
        for unit, (name, tex) in enumerate(textures.items()):
            tex.use(location=unit)
            prog[name].value = unit
        uniforms = {
            "u_base_factor": tuple(scene.base_factor),
            "u_nscale": tuple(scene.normal_scale), "u_nbias": tuple(scene.normal_bias),
            "u_use_normal": int(scene.normal is not None and scene.tangents is not None),
            "u_occ_ch": int(scene.occlusion_channel),
            "u_occ_strength": float(scene.occlusion_strength),
            "u_rough_ch": int(scene.rough_channel), "u_metal_ch": int(scene.metal_channel),
            "u_metal_tex": int(scene.metal_from_texture and scene.rough is not None),
            "u_rough_factor": float(scene.roughness_factor),
            "u_metal_factor": float(scene.metallic_factor),
        }
        for name, value in uniforms.items():
            if name in prog:
                prog[name].value = value

        color_ms = keep(ctx.renderbuffer((side, side), 4, samples=samples, dtype="f4"))
        depth_ms = keep(ctx.depth_renderbuffer((side, side), samples=samples))
        fbo_ms = keep(ctx.framebuffer(color_attachments=[color_ms], depth_attachment=depth_ms))
        if samples:
            color = keep(ctx.renderbuffer((side, side), 4, dtype="f4"))
            fbo = keep(ctx.framebuffer(color_attachments=[color]))
        else:
            fbo = fbo_ms

        centre, radius = _bounding_sphere(scene.positions)
        dist = radius / math.sin(math.radians(FOV_DEG) / 2.0) * 1.08
        near, far = max(dist - radius * 1.5, dist * 1e-3), dist + radius * 1.5
        proj = _perspective(FOV_DEG, 1.0, near, far)
        elev = math.radians(ELEVATION_DEG)
        up = np.array([0.0, 1.0, 0.0])
        out = np.empty((size, size * views, 3), np.float64)
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.disable(moderngl.CULL_FACE | moderngl.BLEND)
        for k in range(views):
            az = math.radians(FIRST_AZIMUTH_DEG + 360.0 * k / views)
            offset = np.array([math.sin(az) * math.cos(elev), math.sin(elev),
                               math.cos(az) * math.cos(elev)])
            eye = centre + dist * offset
            view = _look_at(eye, centre, up)
            cam_to_world = np.linalg.inv(view)[:3, :3]
            key = cam_to_world @ np.array([-0.55, 0.65, 0.55])
            fill = cam_to_world @ np.array([0.7, -0.25, 0.45])
            prog["u_view_proj"].write((proj @ view).T.astype("f4").tobytes())
            prog["u_eye"].value = tuple(eye)
            prog["u_key_dir"].value = tuple(key / np.linalg.norm(key))
            prog["u_fill_dir"].value = tuple(fill / np.linalg.norm(fill))
            fbo_ms.use()
            ctx.viewport = (0, 0, side, side)
            fbo_ms.clear(*BACKGROUND, 1.0, depth=1.0)
            vao.render(moderngl.TRIANGLES)
            if samples:
                ctx.copy_framebuffer(fbo, fbo_ms)
            raw = np.frombuffer(fbo.read(components=4, dtype="f4"), np.float32)
            img = raw.reshape(side, side, 4)[::-1, :, :3].astype(np.float64)
            img = img.reshape(size, ss, size, ss, 3).mean(axis=(1, 3))
            out[:, k * size:(k + 1) * size] = img
        return out
    finally:
        ctx.disable(moderngl.DEPTH_TEST)
        for obj in reversed(resources):
            obj.release()
