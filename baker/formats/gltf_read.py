"""glTF 2.0 reader: the one parser of ``.glb`` / ``.gltf`` files, shared by the loader's
texture lookup (:mod:`baker.pipeline.input_textures`) and the preview
(:mod:`baker.app.preview`).

:func:`read_gltf` parses the container (glTF 2.0 §4.4: the GLB header, its JSON and BIN
chunks, each 4-byte aligned; or a JSON ``.gltf``) into a :class:`GltfFile`, which resolves
buffers (the BIN chunk, ``data:`` URIs, files relative to the asset), bufferViews,
accessors (strided or packed, normalised integers, no sparse accessors), images (embedded
bytes or files) and the node hierarchy (``matrix`` or TRS, composed from the scene's root
nodes).  Nothing is decoded eagerly; images come back as bytes, decoded by the caller with
:func:`baker.formats.images.decode_image`.

Every problem is a :class:`GltfError` (a ``ValueError``) naming the file.
"""

from __future__ import annotations

import base64
import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np

_GLB_MAGIC = 0x46546C67                # "glTF"
_CHUNK_JSON = 0x4E4F534A               # "JSON"
_CHUNK_BIN = 0x004E4942                # "BIN\0"
_COMPONENTS = {5120: np.int8, 5121: np.uint8, 5122: np.int16, 5123: np.uint16,
               5125: np.uint32, 5126: np.float32}
_NORMALISE = {5120: 127.0, 5121: 255.0, 5122: 32767.0, 5123: 65535.0}
_TYPE_SIZE = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
#: Deepest node hierarchy followed (deeper means a cycle in a malformed file).
MAX_NODE_DEPTH = 64
MODE_TRIANGLES = 4


class GltfError(ValueError):
    """A glTF file that cannot be read; the message names the file."""


@dataclass
class GltfFile:
    """A parsed glTF asset: ``doc`` (the JSON object), ``binary`` (the GLB BIN chunk or
    None) and ``path`` (for relative URIs and messages)."""

    path: Path
    doc: dict
    binary: bytes | None = None
    _buffers: dict[int, bytes] = field(default_factory=dict, repr=False)

    def _fail(self, what: str) -> GltfError:
        return GltfError(f"{self.path}: {what}")

    # -------------------------------------------------------------- buffers

    def read_uri(self, uri: str) -> bytes:
        """The bytes of a ``data:`` URI or of a file relative to the asset."""
        if uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            return base64.b64decode(payload) if head.endswith(";base64") \
                else unquote(payload).encode()
        target = self.path.parent / unquote(uri)
        try:
            return target.read_bytes()
        except OSError as exc:
            raise self._fail(f"cannot read {target}: {exc}") from exc

    def buffer(self, i: int) -> bytes:
        if i not in self._buffers:
            b = self.doc["buffers"][i]
            if "uri" in b:
                self._buffers[i] = self.read_uri(b["uri"])
            elif i == 0 and self.binary is not None:
                self._buffers[i] = self.binary
            else:
                raise self._fail(f"buffer {i} has no data")
        return self._buffers[i]

    def view_bytes(self, i: int) -> tuple[bytes, int, int | None]:
        """(buffer, byte offset, byte stride or None) of bufferView ``i``."""
        v = self.doc["bufferViews"][i]
        buf = self.buffer(v["buffer"])
        start, n = int(v.get("byteOffset", 0)), int(v["byteLength"])
        if start + n > len(buf):
            raise self._fail(f"bufferView {i} runs past its buffer")
        return buf, start, v.get("byteStride")

    def accessor(self, i: int) -> np.ndarray:
        """Accessor ``i`` as (count, components): float64 for floats and normalised
        integers, the stored integer type otherwise."""
        a = self.doc["accessors"][i]
        if "sparse" in a:
            raise self._fail(f"sparse accessor {i} is not supported")
        dtype = np.dtype(_COMPONENTS[a["componentType"]]).newbyteorder("<")
        ncomp, count = _TYPE_SIZE[a["type"]], int(a["count"])
        if "bufferView" not in a:
            return np.zeros((count, ncomp), np.float64)
        buf, start, stride = self.view_bytes(a["bufferView"])
        start += int(a.get("byteOffset", 0))
        elem = dtype.itemsize * ncomp
        stride = int(stride or elem)
        need = start + stride * (count - 1) + elem if count else start
        if need > len(buf):
            raise self._fail(f"accessor {i} runs past its buffer")
        if count:
            raw = np.frombuffer(buf, np.uint8, count=need - start, offset=start)
            rows = np.lib.stride_tricks.as_strided(raw, (count, elem), (stride, 1))
            out = np.ascontiguousarray(rows).view(dtype).reshape(count, ncomp)
        else:
            out = np.zeros((0, ncomp), dtype)
        out = out.astype(np.float64) if dtype.kind == "f" else out
        if a.get("normalized") and a["componentType"] in _NORMALISE:
            out = np.maximum(out.astype(np.float64) / _NORMALISE[a["componentType"]], -1.0)
        return out

    # -------------------------------------------------------------- images

    def image_uri_file(self, image: int) -> Path | None:
        """The file of image ``image`` when it is an external URI (not ``data:``), else
        None (the image is embedded)."""
        img = self.doc["images"][image]
        uri = img.get("uri")
        if uri is None or uri.startswith("data:"):
            return None
        return self.path.parent / unquote(uri)

    def image_bytes(self, image: int) -> tuple[bytes, str]:
        """(encoded bytes, a name for messages) of image ``image``."""
        img = self.doc["images"][image]
        if "bufferView" in img:
            buf, start, _ = self.view_bytes(img["bufferView"])
            n = int(self.doc["bufferViews"][img["bufferView"]]["byteLength"])
            return buf[start:start + n], img.get("name", f"image {image}")
        if "uri" in img:
            return self.read_uri(img["uri"]), img["uri"]
        raise self._fail(f"image {image} has neither bufferView nor uri")

    def texture_image(self, texture: int) -> int:
        """The image index (``source``) of texture ``texture``."""
        src = self.doc["textures"][texture].get("source")
        if src is None:
            raise self._fail(f"texture {texture} has no source image")
        return int(src)

    # -------------------------------------------------------------- scene

    def first_triangles(self) -> tuple[int, int, np.ndarray]:
        """(mesh, primitive, 4×4 world matrix) of the first ``TRIANGLES`` primitive with
        positions reached from the scene's root nodes (depth first), else of the first such
        primitive of any mesh (identity matrix)."""
        doc = self.doc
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
            if depth > MAX_NODE_DEPTH:
                raise self._fail("node hierarchy too deep (cycle?)")
            node = nodes[i]
            world = parent @ node_matrix(node)
            if "mesh" in node:
                k = _triangle_primitive(doc["meshes"][node["mesh"]])
                if k is not None:
                    return node["mesh"], k, world
            stack.extend((c, world, depth + 1) for c in reversed(node.get("children", [])))
        for m, mesh in enumerate(doc.get("meshes", [])):   # meshes without nodes
            k = _triangle_primitive(mesh)
            if k is not None:
                return m, k, np.eye(4)
        raise self._fail("no TRIANGLES mesh primitive")


def _triangle_primitive(mesh: dict) -> int | None:
    for k, prim in enumerate(mesh["primitives"]):
        if prim.get("mode", MODE_TRIANGLES) == MODE_TRIANGLES and \
                "POSITION" in prim.get("attributes", {}):
            return k
    return None


def node_matrix(node: dict) -> np.ndarray:
    """A node's local 4×4 transform (column convention): ``matrix`` (stored column-major)
    or translation · rotation (unit quaternion x, y, z, w) · scale."""
    if "matrix" in node:
        return np.asarray(node["matrix"], np.float64).reshape(4, 4).T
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


def parse_glb(data: bytes, path: Path) -> tuple[dict, bytes | None]:
    """(JSON document, BIN chunk or None) of GLB bytes (glTF 2.0 §4.4)."""
    if len(data) < 20:
        raise GltfError(f"{path}: not a GLB file (too short)")
    magic, version, length = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC:
        raise GltfError(f"{path}: not a GLB file (bad magic)")
    if version != 2:
        raise GltfError(f"{path}: GLB version {version}, only 2 is supported")
    if length > len(data):
        raise GltfError(f"{path}: truncated GLB ({len(data)} of {length} bytes)")
    doc, binary, offset = None, None, 12
    while offset + 8 <= length:
        chunk_len, chunk_type = struct.unpack_from("<II", data, offset)
        body = data[offset + 8: offset + 8 + chunk_len]
        if len(body) != chunk_len:
            raise GltfError(f"{path}: truncated GLB chunk")
        if chunk_type == _CHUNK_JSON and doc is None:
            doc = json.loads(body.decode("utf-8"))
        elif chunk_type == _CHUNK_BIN and binary is None:
            binary = bytes(body)
        offset += 8 + ((chunk_len + 3) & ~3)
    if doc is None:
        raise GltfError(f"{path}: GLB without a JSON chunk")
    return doc, binary


def read_gltf(path) -> GltfFile:
    """Parse a ``.glb`` or ``.gltf`` file (see the module notes).

    Raises
    ------
    GltfError
        When the file is missing, not glTF, or malformed (the message names it).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise GltfError(f"{p}: cannot read: {exc}") from None
    try:
        if p.suffix.lower() == ".glb" or data[:4] == b"glTF":
            doc, binary = parse_glb(data, p)
        else:
            doc, binary = json.loads(data.decode("utf-8")), None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise GltfError(f"{p}: not a glTF JSON document: {exc}") from None
    if not isinstance(doc, dict) or "asset" not in doc:
        raise GltfError(f"{p}: not a glTF document (no 'asset')")
    return GltfFile(p, doc, binary)
