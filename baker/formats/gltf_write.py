"""glTF 2.0 writer: an :class:`~baker.package.asset.AssetPackage` as ``.glb`` or ``.gltf``.

Gather → format objects → serialise: the package was checked when it was made
(:class:`~baker.package.asset.AssetPackage`), :func:`build_document` turns it into the
glTF JSON object and one binary buffer, and the two serialisers write a GLB container or a
``.gltf`` with its ``.bin``.  This module imports neither ``sim`` nor moderngl.

What is written
---------------
* **Mesh** ``<name>``: one ``TRIANGLES`` primitive with ``POSITION`` (float32, with the
  ``min``/``max`` the spec requires), ``NORMAL``, ``TANGENT`` (float32 vec4, w = ±1) and
  ``TEXCOORD_0`` (``pkg.uv``, already in glTF's convention: (0, 0) top-left), indexed by
  uint16 when every index fits below the uint16 primitive-restart value 65535, else
  uint32.  The tangents are the frame the normal map was baked in
  (``baker.pipeline.tangents``);
  they are always written, so engines use them instead of generating MikkTSpace ones
  (docs/conventions.md, "tangent basis").  Normals and tangents are renormalised in float64
  before the float32 cast and the handedness is snapped to exactly ±1, which the
  validator checks.
* **Material** ``<name>_material``, metallic-roughness: ``baseColorTexture`` =
  ``maps.base_color`` (sRGB by the spec), ``normalTexture`` = ``maps.normal``, and one
  image ``maps.orm`` (R = occlusion, G = roughness, B = metal) as both
  ``occlusionTexture`` (glTF reads R) and ``metallicRoughnessTexture`` (G, B);
  ``metallicFactor`` and ``roughnessFactor`` are 1 so the texture values are used as
  they are.  One sampler: ``REPEAT`` in s and t, ``LINEAR_MIPMAP_LINEAR`` minification,
  ``LINEAR`` magnification, all explicit.
* **Crack curves** (only when ``pkg.cracks.edges`` is non-empty): a second mesh and node
  ``<name>_cracks`` with one ``LINES`` primitive, ``POSITION`` (float32, min/max) and
  ``TEXCOORD_0`` from ``pkg.cracks.points`` / ``pkg.cracks.uv``, uint32 indices.  It has
  no material: glTF's default material applies, which the validator accepts silently.
* **Nodes**: both at the scene root.  glTF is +Y up in metres: a ``"Z"``-up package gets
  the node rotation −90° about X (Z-up → Y-up) and ``meters_per_unit ≠ 1`` a uniform
  node scale; the vertex data stay exactly the package's.
* **Root extras** ``{"crackbake": {"data_maps": {name: uri}, "height": {...},
  "normal_green_down": bool, **pkg.extras}}``.  glTF has no height slot and no ratified
  extension for one (docs/conventions.md, "height in glTF"), so the data maps and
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
Every texture of the package is a file beside the asset (written first, by
:func:`baker.formats.write.write_textures`, under its ``Texture.file`` name); this writer
references them by relative, percent-encoded URIs.  ``.glb``: one file; the three
material images are embedded in the BIN chunk (one bufferView each, ``image/png``).
``.gltf``: the JSON and ``<stem>.bin``, the images by URI.  Data maps are referenced the
same way for both containers.  Each file is written to a temporary file in its folder and
renamed over the destination (``os.replace``) when complete, the ``.bin`` before the
``.gltf``, so a reader never sees a document whose resources are missing.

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

from baker.package.asset import AssetPackage, Texture

from .atomic import write_bytes

#: ``asset.generator`` and ``asset.version`` of every document.
GENERATOR = "crackbake"
GLTF_VERSION = "2.0"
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
# a quaternion (x, y, z, w) of −90° about X: maps +Z up to +Y up
_Z_UP_TO_Y_UP = [-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]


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

def _unit(a: np.ndarray) -> np.ndarray:
    """Rows renormalised in float64 (the package checked they are unit to 1e-3)."""
    a = np.asarray(a, np.float64)
    return a / np.linalg.norm(a, axis=1)[:, None]


def build_document(pkg: AssetPackage, images: list[dict]) -> tuple[dict, bytes]:
    """The glTF JSON object and the binary buffer of a package.

    Parameters
    ----------
    pkg : AssetPackage
        The asset (checked when it was made).
    images : list of dict
        Per distinct material image, in slot order (base colour, normal, ORM):
        ``{"texture": Texture, "uri": str}`` or ``{"texture": Texture, "data": bytes}``
        (embedded in the buffer, for GLB).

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
    pos, faces = pkg.positions, pkg.faces
    k = len(pos)
    nrm = _unit(pkg.normals)
    tan = np.asarray(pkg.tangents, np.float64)
    tan = np.column_stack([_unit(tan[:, :3]), np.where(tan[:, 3] < 0.0, -1.0, 1.0)])
    uv = np.asarray(pkg.uv, np.float64)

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

    points, crack_uv, edges = pkg.cracks.curves()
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
    image_index: dict[int, int] = {}
    for img in images:
        entry = {"name": Path(img["texture"].file).stem}
        if "data" in img:
            entry["bufferView"] = buf.add(img["data"])
        else:
            entry["uri"] = img["uri"]
        entry["mimeType"] = "image/png"    # material slots are 8-bit PNG (package check)
        image_index[id(img["texture"])] = len(gltf_images)
        gltf_images.append(entry)
    textures = [{"sampler": 0, "source": i} for i in range(len(gltf_images))]

    maps = pkg.maps

    def texture(t: Texture) -> int:
        return image_index[id(t)]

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

    crackbake: dict = {"data_maps": {name: quote(t.file) for name, t in pkg.data_maps.items()}}
    if maps.height is not None:
        crackbake["height"] = {"uri": quote(maps.height.file), "scale": float(maps.height_scale),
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
        The asset; its textures must already be written beside ``path``
        (:func:`baker.formats.write.write_textures`).
    path : str or os.PathLike
        Destination ending in ``.glb`` (one binary file, material images embedded) or
        ``.gltf`` (JSON plus ``<stem>.bin``).

    Returns
    -------
    list of pathlib.Path
        Every file of the asset: the ``.glb``/``.gltf`` first, then the ``.bin``, the
        texture images and the data maps (``maps.height`` included), absolute and without
        duplicates.

    Raises
    ------
    ValueError
        For a bad suffix.
    FileNotFoundError
        When a texture of the package is not beside ``path``.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".glb", ".gltf"):
        raise ValueError(f"path: expected a .glb or .gltf file name, got {path}")
    glb = suffix == ".glb"
    folder = path.parent.resolve()
    shipped = [t for t in pkg.textures() if t not in pkg.frames]
    for t in shipped:
        if not (folder / t.file).is_file():
            raise FileNotFoundError(f"{folder / t.file}: texture {t.file} is not beside "
                                    f"{path.name} (write the package's textures first)")
    images: list[dict] = []
    for slot in ("base_color", "normal", "orm"):
        t = getattr(pkg.maps, slot)
        if any(img["texture"] is t for img in images):
            continue
        images.append({"texture": t, "data": (folder / t.file).read_bytes()} if glb
                      else {"texture": t, "uri": quote(t.file)})
    document, buffer = build_document(pkg, images)
    bin_path = path.with_suffix(".bin")
    if glb:
        write_bytes(path, glb_bytes(document, buffer))
        written = [path.resolve()]
    else:
        document["buffers"][0] = {"uri": quote(bin_path.name), **document["buffers"][0]}
        write_bytes(bin_path, buffer)
        write_bytes(path, _json_bytes(document, indent=2) + b"\n")
        written = [path.resolve(), bin_path.resolve()]
    return written + [folder / t.file for t in shipped]
