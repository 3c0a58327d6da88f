"""glTF 2.0 writer: an :class:`~baker.package.AssetPackage` as ``.glb`` or ``.gltf``.

Gather → format objects → serialise (STYLE.md §10): :func:`write_gltf` checks the package,
:func:`build_document` turns it into the glTF JSON object and one binary buffer, and the
two serialisers write a GLB container or a ``.gltf`` with its ``.bin`` and image files.
This module imports neither ``sim`` nor moderngl.

What is written
---------------
* **Mesh** ``<name>``: one ``TRIANGLES`` primitive with ``POSITION`` (float32, with the
  ``min``/``max`` the spec requires), ``NORMAL``, ``TANGENT`` (float32 vec4, w = ±1) and
  ``TEXCOORD_0`` (``pkg.uv``, already in glTF's convention: (0, 0) top-left), indexed by
  uint16 when every index fits below the uint16 primitive-restart value 65535, else
  uint32.  The tangents are the frame the normal map was baked in (``baker.tangents``);
  they are always written, so engines use them instead of generating MikkTSpace ones
  (CONVENTIONS.md, "tangent basis").  Normals and tangents are renormalised in float64
  before the float32 cast and the handedness is snapped to exactly ±1, which the
  validator checks.
* **Material** ``<name>_material``, metallic-roughness: ``baseColorTexture`` =
  ``maps.base_color`` (sRGB by the spec), ``normalTexture`` = ``maps.normal``, and one
  image ``maps.orm`` (R = occlusion, G = roughness, B = metal) as both
  ``occlusionTexture`` (glTF reads R) and ``metallicRoughnessTexture`` (G, B);
  ``metallicFactor`` and ``roughnessFactor`` are 1 so the texture values are used as
  they are.  One sampler: ``REPEAT`` in s and t, ``LINEAR_MIPMAP_LINEAR`` minification,
  ``LINEAR`` magnification, all explicit.
* **Crack curves** (only when ``pkg.crack_edges`` is non-empty): a second mesh and node
  ``<name>_cracks`` with one ``LINES`` primitive, ``POSITION`` (float32, min/max) and
  ``TEXCOORD_0`` from ``pkg.crack_points`` / ``pkg.crack_uv``, uint32 indices.  It has
  no material: glTF's default material applies, which the validator accepts silently.
* **Nodes**: both at the scene root.  glTF is +Y up in metres: a ``"Z"``-up package gets
  the node rotation −90° about X (Z-up → Y-up) and ``meters_per_unit ≠ 1`` a uniform
  node scale; the vertex data stay exactly the package's.
* **Root extras** ``{"crackbake": {"data_maps": {name: uri}, "height": {...},
  "normal_green_down": bool, **pkg.extras}}``.  glTF has no height slot and no ratified
  extension for one (CONVENTIONS.md, "height in glTF"), so the data maps and
  ``maps.height`` are *not* images of the document: they are shipped as files beside the
  asset and named here by relative URI (``"height"`` also carries ``scale`` and
  ``offset``: displacement = offset + texel · scale mesh units along the normal).
  ``"data_maps"``, ``"height"`` and ``"normal_green_down"`` are reserved keys of
  ``pkg.extras``.
* **DirectX normal maps.**  glTF defines the normal texture's green channel as +Y
  ("OpenGL").  A package with ``maps.normal_green_down`` (a −Y map made for Unreal) is
  still written as is, but the flag is recorded in the root extras and in the
  ``normalTexture``'s own ``extras`` (``{"crackbake": {"normal_green_down": true}}``): a
  reader that ignores it shows inverted bumps along v.  Flip the green channel (bake
  with the OpenGL convention) for assets meant for glTF viewers.

Files
-----
``.glb``: one file; the three texture images are embedded in the BIN chunk (one
bufferView each, with ``mimeType``).  ``.gltf``: the JSON, ``<stem>.bin`` and every image
beside it, referenced by relative, percent-encoded URIs.  A texture or data map that
already lies in the output folder (or below it) is referenced where it is; one from
elsewhere is copied into the output folder under its own file name (two different
sources with one name are refused).  Data maps are shipped the same way for both
containers.  Every file is written to a temporary file in its folder and renamed over
the destination (``os.replace``) when complete, resources first and the ``.gltf``/
``.glb`` last, so a reader never sees a document whose resources are missing.

Only 8-bit PNG and 8-bit (baseline or progressive) JPEG go into texture slots, as the
spec requires; the format is read from the file's bytes, not its name.

Determinism: the output bytes depend only on the package and the files' bytes.  JSON keys
are written in a fixed order (insertion order of the builders below), floats with
Python's shortest round-trip repr, NaN refused; buffers are little-endian float32 /
uint16 / uint32, every bufferView starts on a 4-byte boundary, the GLB JSON chunk is
padded with spaces and the BIN chunk with zeros to 4 bytes (glTF 2.0 §4.4.3).  No
timestamps are written anywhere.
"""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path
from typing import ClassVar
from urllib.parse import quote

import numpy as np

from baker.formats.atomic import copy_file, write_bytes
from baker.package import AssetPackage
from baker.pipeline.meshcheck import checked_mesh

#: ``asset.generator`` and ``asset.version`` of every document.
GENERATOR = "crackbake"
GLTF_VERSION = "2.0"
#: Normals and tangents must have unit length to within this (relative) before they are
#: renormalised: larger deviations mean a caller bug, not rounding.
UNIT_TOLERANCE = 1e-3
#: Handedness w must lie this close to ±1 before it is snapped.
HANDEDNESS_TOLERANCE = 1e-3
#: Reserved keys of the root ``extras["crackbake"]`` (``pkg.extras`` may not use them).
RESERVED_EXTRAS = ("data_maps", "height", "normal_green_down")

# glTF / OpenGL enums (glTF 2.0 §5)
_BYTE_ALIGN = 4
_UNSIGNED_SHORT = 5123
_UNSIGNED_INT = 5125
_FLOAT = 5126
_ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963
_MODE_LINES = 1
_MODE_TRIANGLES = 4
_LINEAR = 9729
_LINEAR_MIPMAP_LINEAR = 9987
_REPEAT = 10497
_UINT16_RESTART = 65535                # a uint16 index may not take this value
# GLB container (glTF 2.0 §4.4)
_GLB_MAGIC = 0x46546C67                # "glTF"
_GLB_VERSION = 2
_CHUNK_JSON = 0x4E4F534A               # "JSON"
_CHUNK_BIN = 0x004E4942                # "BIN\0"
# image signatures
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_JPEG_SOI = b"\xff\xd8"
# JPEG start-of-frame markers (all SOFn but DHT C4, JPG C8, DAC CC); precision follows
_JPEG_SOF = frozenset((0xC0, 0xC1, 0xC2, 0xC3, 0xC5, 0xC6, 0xC7,
                       0xC9, 0xCA, 0xCB, 0xCD, 0xCE, 0xCF))
# a quaternion (x, y, z, w) of −90° about X: maps +Z up to +Y up
_Z_UP_TO_Y_UP = [-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]


# --------------------------------------------------------------------------- images

def texture_mime_type(path) -> str:
    """MIME type of an image allowed in a glTF texture slot: an 8-bit PNG or JPEG.

    Parameters
    ----------
    path : str or os.PathLike
        The image file; its bytes decide, not its name.

    Returns
    -------
    str
        ``"image/png"`` or ``"image/jpeg"``.

    Raises
    ------
    ValueError
        Naming the file, when it is neither PNG nor JPEG, or has another bit depth than 8
        per channel (e.g. a 16-bit PNG, a 12-bit JPEG, a 1/2/4-bit palette PNG).
    FileNotFoundError
        When the file does not exist.
    """
    return _texture_mime_type(Path(path), Path(path).read_bytes())


def _texture_mime_type(path: Path, data: bytes) -> str:
    if data.startswith(_PNG_SIGNATURE):
        # the first chunk must be IHDR: length 13, type, width, height, bit depth, …
        if len(data) < 33 or data[12:16] != b"IHDR":
            raise ValueError(f"{path}: a PNG without a valid IHDR header")
        depth, color_type = data[24], data[25]
        if depth != 8:
            raise ValueError(f"{path}: a {depth}-bit PNG (colour type {color_type}); glTF "
                             f"texture slots take only 8-bit PNG or JPEG images")
        return "image/png"
    if data.startswith(_JPEG_SOI):
        precision = _jpeg_precision(path, data)
        if precision != 8:
            raise ValueError(f"{path}: a {precision}-bit JPEG; glTF texture slots take only "
                             f"8-bit PNG or JPEG images")
        return "image/jpeg"
    raise ValueError(f"{path}: not a PNG or JPEG image; glTF texture slots take only 8-bit "
                     f"PNG or JPEG images")


def _jpeg_precision(path: Path, data: bytes) -> int:
    """Sample precision (bits) of a JPEG, from its first start-of-frame segment."""
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            break
        marker = data[i + 1]
        if marker == 0xFF:                       # fill byte
            i += 1
            continue
        if marker == 0x01 or 0xD0 <= marker <= 0xD8:   # markers without a length
            i += 2
            continue
        if marker in _JPEG_SOF:
            if i + 4 < len(data):
                return data[i + 4]
            break
        if marker in (0xD9, 0xDA):               # end of image / scan before any frame
            break
        i += 2 + int.from_bytes(data[i + 2:i + 4], "big")
    raise ValueError(f"{path}: a JPEG without a readable start-of-frame header")


# --------------------------------------------------------------------------- checks

def _unit_rows(a: np.ndarray, name: str) -> np.ndarray:
    """Rows of ``a`` renormalised, or ValueError when one is far from unit length."""
    n = np.linalg.norm(a, axis=1)
    bad = ~(np.abs(n - 1.0) <= UNIT_TOLERANCE)   # NaN counts as bad
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: expected unit vectors, row {i} has length {n[i]!r} "
                         f"({int(bad.sum())} rows off by more than {UNIT_TOLERANCE})")
    return a / n[:, None]


def _float_array(a, shape_tail: tuple[int, ...], rows: int | None, name: str) -> np.ndarray:
    arr = np.asarray(a)
    if arr.ndim != 1 + len(shape_tail) or arr.shape[1:] != shape_tail or (
            rows is not None and arr.shape[0] != rows):
        want = f"({rows if rows is not None else 'N'}, {', '.join(map(str, shape_tail))})"
        raise ValueError(f"{name}: expected a {want} float array, got shape {arr.shape}")
    if not (np.issubdtype(arr.dtype, np.floating) or np.issubdtype(arr.dtype, np.integer)):
        raise ValueError(f"{name}: expected a float array, got dtype {arr.dtype}")
    arr = np.asarray(arr, np.float64)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, found NaN or inf")
    if not np.all(np.isfinite(arr.astype(np.float32))):
        raise ValueError(f"{name}: values overflow float32")
    return arr


def _check_lines(pkg: AssetPackage) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crack points (P, 3), uv (P, 2) and edges (E, 2) int64, checked."""
    edges = np.asarray(pkg.crack_edges)
    if edges.ndim != 2 or edges.shape[1] != 2:
        raise ValueError(f"crack_edges: expected an (E, 2) int array, got shape {edges.shape}")
    if edges.size and not np.issubdtype(edges.dtype, np.integer):
        raise ValueError(f"crack_edges: expected integer point indices, got dtype {edges.dtype}")
    edges = np.ascontiguousarray(edges, dtype=np.int64)
    points = _float_array(pkg.crack_points, (3,), None, "crack_points")
    uv = _float_array(pkg.crack_uv, (2,), len(points), "crack_uv")
    if edges.size and (edges.min() < 0 or edges.max() >= len(points)):
        raise ValueError(f"crack_edges: expected indices in [0, {len(points)}), "
                         f"got [{edges.min()}, {edges.max()}]")
    return points, uv, edges


def _check_extras(pkg: AssetPackage) -> dict:
    if not isinstance(pkg.extras, dict):
        raise TypeError(f"extras: expected a dict, got {type(pkg.extras).__name__}")
    clash = [k for k in RESERVED_EXTRAS if k in pkg.extras]
    if clash:
        raise ValueError(f"extras: keys {clash} are reserved for the exporter "
                         f"(reserved: {list(RESERVED_EXTRAS)})")
    try:
        json.dumps(pkg.extras, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"extras: expected JSON-serialisable values without NaN: {exc}") from exc
    return pkg.extras


# --------------------------------------------------------------------------- buffer

class _BinaryBuffer:
    """One glTF buffer assembled from 4-byte-aligned bufferViews."""

    def __init__(self) -> None:
        self._parts: list[bytes] = []
        self._length = 0
        self.views: list[dict] = []

    def add(self, data: bytes, target: int | None = None) -> int:
        """Append ``data`` as a new bufferView; returns its index."""
        pad = -self._length % _BYTE_ALIGN
        if pad:
            self._parts.append(b"\0" * pad)
            self._length += pad
        view = {"buffer": 0, "byteOffset": self._length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self._parts.append(data)
        self._length += len(data)
        self.views.append(view)
        return len(self.views) - 1

    def bytes(self) -> bytes:
        """The buffer, zero-padded to a multiple of 4 bytes."""
        data = b"".join(self._parts)
        return data + b"\0" * (-len(data) % _BYTE_ALIGN)


class _Accessors:
    """Accessors over a :class:`_BinaryBuffer` (one tightly packed bufferView each)."""

    _TYPES: ClassVar[dict[int, str]] = {1: "SCALAR", 2: "VEC2", 3: "VEC3", 4: "VEC4"}

    def __init__(self, buffer: _BinaryBuffer) -> None:
        self.buffer = buffer
        self.items: list[dict] = []

    def floats(self, values: np.ndarray, *, bounds: bool = False) -> int:
        """A float32 VECn attribute accessor; ``bounds`` adds min/max (POSITION)."""
        a = np.ascontiguousarray(values, dtype="<f4")
        acc = {"bufferView": self.buffer.add(a.tobytes(), _ARRAY_BUFFER),
               "componentType": _FLOAT, "count": int(a.shape[0]),
               "type": self._TYPES[a.shape[1]]}
        if bounds:
            # exact float32 values: the validator compares them with the data bit for bit
            acc["min"] = [float(v) for v in a.min(axis=0)]
            acc["max"] = [float(v) for v in a.max(axis=0)]
        self.items.append(acc)
        return len(self.items) - 1

    def indices(self, values: np.ndarray, vertex_count: int, *, allow_short: bool) -> int:
        """A SCALAR index accessor: uint16 when allowed and every index fits, else uint32."""
        short = allow_short and vertex_count <= _UINT16_RESTART   # max index ≤ 65534
        a = np.ascontiguousarray(values.reshape(-1), dtype="<u2" if short else "<u4")
        acc = {"bufferView": self.buffer.add(a.tobytes(), _ELEMENT_ARRAY_BUFFER),
               "componentType": _UNSIGNED_SHORT if short else _UNSIGNED_INT,
               "count": int(a.size), "type": "SCALAR"}
        self.items.append(acc)
        return len(self.items) - 1


# --------------------------------------------------------------------------- document

def _placement(src: Path, out_dir: Path) -> tuple[str, Path]:
    """(relative URI, destination) of a resource file shipped with an asset in ``out_dir``.

    A file inside ``out_dir`` stays where it is; any other is copied to ``out_dir``.
    """
    resolved = src.resolve()
    try:
        rel = resolved.relative_to(out_dir.resolve()).as_posix()
        return quote(rel, safe="/"), resolved
    except ValueError:
        return quote(src.name), out_dir.resolve() / src.name


class _Resources:
    """Files shipped beside the asset: where each goes, refusing name clashes."""

    def __init__(self, out_dir: Path, reserved: list[Path]) -> None:
        self.out_dir = out_dir
        self._reserved = {p.resolve() for p in reserved}
        self._by_dest: dict[Path, Path] = {}
        self.uris: dict[Path, str] = {}

    def add(self, src: Path, what: str) -> str:
        src = Path(src)
        if not src.is_file():
            raise FileNotFoundError(f"{what}: no such file {src}")
        uri, dest = _placement(src, self.out_dir)
        if dest in self._reserved:
            raise ValueError(f"{what}: {src} would be copied over the asset's own file {dest}")
        other = self._by_dest.get(dest)
        if other is not None and other != src.resolve():
            raise ValueError(f"{what}: {src} and {other} would both be copied to {dest}; "
                             f"rename one of them")
        self._by_dest[dest] = src.resolve()
        self.uris[dest] = uri
        return uri

    def copies(self) -> list[tuple[Path, Path]]:
        """(source, destination) of every file that must be copied, in insertion order."""
        return [(s, d) for d, s in self._by_dest.items() if s != d]

    def files(self) -> list[Path]:
        return list(self._by_dest)


def build_document(pkg: AssetPackage, images: list[dict], data_map_uris: dict[str, str],
                   height_uri: str | None) -> tuple[dict, bytes]:
    """The glTF JSON object and the binary buffer of a package.

    Parameters
    ----------
    pkg : AssetPackage
        Checked by :func:`write_gltf` (shapes, finiteness, index ranges).
    images : list of dict
        Per distinct texture image, in slot order (base colour, normal, ORM):
        ``{"key": resolved path, "name": str, "mimeType": str}`` plus either ``"uri"``
        (external file) or ``"data"`` (bytes to embed in the buffer, for GLB).
    data_map_uris : dict
        Data-map name → relative URI, for the root extras.
    height_uri : str or None
        Relative URI of ``maps.height``.

    Returns
    -------
    document : dict
        The glTF JSON object (``buffers[0]`` has no ``uri``; the caller adds it for
        ``.gltf``).
    buffer : bytes
        Buffer 0, padded to 4 bytes.
    """
    buf = _BinaryBuffer()
    acc = _Accessors(buf)
    pos, faces = checked_mesh(pkg.positions, pkg.faces)
    k = len(pos)
    nrm = _unit_rows(_float_array(pkg.normals, (3,), k, "normals"), "normals")
    tan = _float_array(pkg.tangents, (4,), k, "tangents")
    w = tan[:, 3]
    if not np.all(np.abs(np.abs(w) - 1.0) <= HANDEDNESS_TOLERANCE):
        raise ValueError("tangents: expected handedness w = ±1 in column 3")
    tan = np.column_stack([_unit_rows(tan[:, :3], "tangents[:, :3]"),
                           np.where(w < 0.0, -1.0, 1.0)])
    uv = _float_array(pkg.uv, (2,), k, "uv")
    if k > 2**32 - 1:
        raise ValueError(f"positions: {k} vertices do not fit uint32 indices")

    primitive = {
        "attributes": {
            "POSITION": acc.floats(pos, bounds=True),
            "NORMAL": acc.floats(nrm),
            "TANGENT": acc.floats(tan),
            "TEXCOORD_0": acc.floats(uv),
        },
        "indices": acc.indices(faces, k, allow_short=True),
        "material": 0,
        "mode": _MODE_TRIANGLES,
    }
    meshes = [{"name": pkg.name, "primitives": [primitive]}]

    points, crack_uv, edges = _check_lines(pkg)
    if len(edges):
        lines = {
            "attributes": {
                "POSITION": acc.floats(points, bounds=True),
                "TEXCOORD_0": acc.floats(crack_uv),
            },
            "indices": acc.indices(edges, len(points), allow_short=False),
            "mode": _MODE_LINES,
        }
        meshes.append({"name": f"{pkg.name}_cracks", "primitives": [lines]})

    transform: dict = {}
    if pkg.up_axis == "Z":
        transform["rotation"] = list(_Z_UP_TO_Y_UP)
    if pkg.meters_per_unit != 1.0:
        transform["scale"] = [float(pkg.meters_per_unit)] * 3
    nodes = [{"name": m["name"], "mesh": i, **transform} for i, m in enumerate(meshes)]

    # images: embedded ones become bufferViews (after the geometry, in slot order)
    gltf_images = []
    image_index: dict[Path, int] = {}
    for img in images:
        entry = {"name": img["name"]}
        if "data" in img:
            entry["bufferView"] = buf.add(img["data"])
            entry["mimeType"] = img["mimeType"]
        else:
            entry["uri"] = img["uri"]
            entry["mimeType"] = img["mimeType"]
        image_index[img["key"]] = len(gltf_images)
        gltf_images.append(entry)
    textures = [{"sampler": 0, "source": i} for i in range(len(gltf_images))]

    maps = pkg.maps

    def texture(p: Path) -> int:
        return image_index[Path(p).resolve()]

    normal_info: dict = {"index": texture(maps.normal)}
    if maps.normal_green_down:
        normal_info["extras"] = {"crackbake": {"normal_green_down": True}}
    orm = texture(maps.orm)
    material = {
        "name": f"{pkg.name}_material",
        "pbrMetallicRoughness": {
            "baseColorTexture": {"index": texture(maps.base_color)},
            "metallicFactor": 1.0,
            "roughnessFactor": 1.0,
            "metallicRoughnessTexture": {"index": orm},
        },
        "normalTexture": normal_info,
        "occlusionTexture": {"index": orm},
    }
    sampler = {"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR,
               "wrapS": _REPEAT, "wrapT": _REPEAT}

    crackbake: dict = {"data_maps": dict(data_map_uris)}
    if height_uri is not None:
        crackbake["height"] = {"uri": height_uri, "scale": float(maps.height_scale),
                               "offset": float(maps.height_offset)}
    crackbake["normal_green_down"] = bool(maps.normal_green_down)
    crackbake.update(pkg.extras)

    data = buf.bytes()
    document = {
        "asset": {"generator": GENERATOR, "version": GLTF_VERSION},
        "scene": 0,
        "scenes": [{"name": pkg.name, "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": [material],
        "textures": textures,
        "samplers": [sampler],
        "images": gltf_images,
        "accessors": acc.items,
        "bufferViews": buf.views,
        "buffers": [{"byteLength": len(data)}],
        "extras": {"crackbake": crackbake},
    }
    return document, data


# --------------------------------------------------------------------------- serialise

def _json_bytes(document: dict, *, indent: int | None) -> bytes:
    separators = (",", ":") if indent is None else (",", ": ")
    return json.dumps(document, ensure_ascii=False, allow_nan=False, indent=indent,
                      separators=separators).encode("utf-8")


def glb_bytes(document: dict, buffer: bytes) -> bytes:
    """A GLB container (glTF 2.0 §4.4): header, JSON chunk padded with spaces, BIN chunk
    padded with zeros (omitted when ``buffer`` is empty)."""
    js = _json_bytes(document, indent=None)
    js += b" " * (-len(js) % _BYTE_ALIGN)
    chunks = struct.pack("<II", len(js), _CHUNK_JSON) + js
    if buffer:
        buffer = buffer + b"\0" * (-len(buffer) % _BYTE_ALIGN)
        chunks += struct.pack("<II", len(buffer), _CHUNK_BIN) + buffer
    return struct.pack("<III", _GLB_MAGIC, _GLB_VERSION, 12 + len(chunks)) + chunks


def write_gltf(pkg: AssetPackage, path) -> list[Path]:
    """Write ``pkg`` as a glTF 2.0 asset (see the module notes for the content).

    Parameters
    ----------
    pkg : AssetPackage
        The asset.  ``maps.base_color``, ``maps.normal`` and ``maps.orm`` must be 8-bit
        PNG or JPEG files; ``data_maps`` and ``maps.height`` may be any file.
    path : str or os.PathLike
        Destination ending in ``.glb`` (one binary file, textures embedded) or ``.gltf``
        (JSON plus ``<stem>.bin`` and the texture files beside it).  Its folder is created
        when missing; data maps (and for ``.gltf`` the textures) are copied into it unless
        they already lie in it.

    Returns
    -------
    list of pathlib.Path
        Every file of the asset: the ``.glb``/``.gltf`` first, then the ``.bin``, the
        texture images and the data maps (``maps.height`` included), absolute and without
        duplicates.

    Raises
    ------
    ValueError
        For a bad extension, array shape, value or name clash, non-JSON extras, or a
        texture that is not an 8-bit PNG/JPEG (the message names the file).
    TypeError
        When ``extras`` or ``data_maps`` is not a dict.
    FileNotFoundError
        When a texture or data map does not exist.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise ValueError(f"path: expected a .glb or .gltf file name, got {path}")
    if not isinstance(pkg.name, str) or not pkg.name:
        raise ValueError(f"name: expected a non-empty string, got {pkg.name!r}")
    if pkg.up_axis not in ("Y", "Z"):
        raise ValueError(f"up_axis: expected 'Y' or 'Z', got {pkg.up_axis!r}")
    if not (math.isfinite(pkg.meters_per_unit) and pkg.meters_per_unit > 0):
        raise ValueError(f"meters_per_unit: expected a positive number, "
                         f"got {pkg.meters_per_unit!r}")
    _check_extras(pkg)
    glb = suffix == ".glb"
    path.parent.mkdir(parents=True, exist_ok=True)
    out_dir = path.parent
    bin_path = path.with_suffix(".bin")
    resources = _Resources(out_dir, [path] if glb else [path, bin_path])

    # textures: read once, check the format, embed (GLB) or place beside (glTF)
    images: list[dict] = []
    seen: set[Path] = set()
    for slot in ("base_color", "normal", "orm"):
        src = Path(getattr(pkg.maps, slot))
        if not src.is_file():
            raise FileNotFoundError(f"maps.{slot}: no such file {src}")
        key = src.resolve()
        if key in seen:
            continue
        seen.add(key)
        data = src.read_bytes()
        img = {"key": key, "name": src.stem, "mimeType": _texture_mime_type(src, data)}
        if glb:
            img["data"] = data
        else:
            img["uri"] = resources.add(src, f"maps.{slot}")
        images.append(img)

    if not isinstance(pkg.data_maps, dict):
        raise TypeError(f"data_maps: expected a dict name → file, "
                         f"got {type(pkg.data_maps).__name__}")
    data_uris = {}
    for name, src in pkg.data_maps.items():
        if not isinstance(name, str) or not name:
            raise ValueError(f"data_maps: expected non-empty string names, got {name!r}")
        data_uris[name] = resources.add(Path(src), f"data_maps[{name!r}]")
    height_uri = None
    if pkg.maps.height is not None:
        height_uri = resources.add(Path(pkg.maps.height), "maps.height")

    document, buffer = build_document(pkg, images, data_uris, height_uri)

    for src, dest in resources.copies():
        copy_file(src, dest)
    if glb:
        write_bytes(path, glb_bytes(document, buffer))
        written = [path.resolve()]
    else:
        document["buffers"][0] = {"uri": quote(bin_path.name), **document["buffers"][0]}
        write_bytes(bin_path, buffer)
        write_bytes(path, _json_bytes(document, indent=2) + b"\n")
        written = [path.resolve(), bin_path.resolve()]
    return written + [f for f in resources.files() if f not in written]
