"""Load a triangle mesh from disk (or from arrays) and repair what files commonly get wrong.

The baker's first step: OBJ, PLY, STL, OFF and glTF/GLB files are read with trimesh;
scenes are flattened with their node transforms; duplicate vertices are welded (STL
files are triangle soups), degenerate and duplicate faces are dropped, and every
repair is counted in :attr:`LoadedMesh.repairs` instead of being printed.

Conventions
-----------
* ``uv`` follows glTF: (0, 0) is the top-left corner of the image, u to the right,
  v *downward* — the same order as the texture's rows and as :mod:`baker.unwrap`.
  OBJ/PLY files (and trimesh) store v upward; they are flipped here (v' = 1 − v).
* Welding merges vertices whose positions (and, when the mesh has UVs, texture
  coordinates) agree to within :data:`WELD_TOL`; UV seams therefore survive.
* Every error raised for bad input is an :class:`InputError` (a ``ValueError``) whose
  message names the file, the field or problem, and what was expected.
"""

from __future__ import annotations

import base64
import json
import os
import re
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote

import numpy as np

#: File suffixes read by :func:`load_mesh` (trimesh file types).
SUPPORTED = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".off": "off", ".gltf": "gltf",
             ".glb": "glb"}

WELD_TOL = 1e-9  #: weld grid × bbox size: exporters write shared corners bit-identical
UV_WELD_TOL = 1e-9  #: weld grid for texture coordinates (absolute, uv is in [0, 1])
AREA_TOL = 1e-12  #: zero-area faces: area ≤ this × size², the threshold CrackMesh rejects


class InputError(ValueError):
    """A mesh file or array could not be used.

    The message reads ``"<source>: <field>: <problem>; expected <expected>"``.

    Attributes
    ----------
    source : str — the file path (or ``<arrays 'name'>`` for in-memory input).
    field : str — the field or stage that failed (``"file"``, ``"positions"``, ``"faces"``…).
    problem : str — what was found.
    expected : str — what was expected instead.
    """

    def __init__(self, source: str | os.PathLike, field: str, problem: str, expected: str):
        self.source = str(source)
        self.field = field
        self.problem = problem
        self.expected = expected
        super().__init__(f"{self.source}: {field}: {problem}; expected {expected}")


@dataclass(frozen=True, eq=False)
class LoadedMesh:
    """A repaired triangle mesh ready for simplification, unwrapping or simulation.

    Attributes
    ----------
    positions : (N, 3) float64 — vertex positions, in the file's units, node transforms
        applied.
    faces : (M, 3) int64 — triangles (vertex indices), winding as in the file (flipped
        under a mirroring node transform so that it stays outward).
    uv : (N, 2) float64 or None — texture coordinates, glTF convention ((0, 0) top-left,
        v down); None when the file has none (or, flattened, when some part has none).
    base_color_texture : Path or (H, W, C) uint8 ndarray or None — the base-colour image:
        a path for a texture file next to the mesh (OBJ ``map_Kd``, PLY ``TextureFile``,
        glTF ``uri``), decoded pixels for an image embedded in a GLB/data URI.
    name : str — the file stem (flattened) or the node name (one mesh per node).
    source : Path or None — the file read (None for :func:`load_mesh_arrays`).
    repairs : dict[str, int] — counts of what was fixed: ``welded_vertices``,
        ``degenerate_faces``, ``duplicate_faces``, ``unused_vertices``; and, when they
        happened, ``skipped_geometries`` (point clouds or paths next to meshes),
        ``dropped_uvs`` (parts whose UVs were dropped because another part had none),
        ``extra_textures`` (other textures ignored when flattening), ``missing_textures``
        (referenced texture files that do not exist or could not be decoded).
    """

    positions: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    base_color_texture: Path | np.ndarray | None
    name: str
    source: Path | None
    repairs: dict[str, int] = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])


# --------------------------------------------------------------------------- public API
def load_mesh(path: str | os.PathLike, *, flatten: bool = True) -> LoadedMesh | list[LoadedMesh]:
    """Read a mesh file and repair it.

    Parameters
    ----------
    path : str or PathLike — an ``.obj``, ``.ply``, ``.stl``, ``.off``, ``.gltf`` or
        ``.glb`` file.
    flatten : bool — True: one :class:`LoadedMesh` with every mesh instance of the scene
        (node transforms applied) merged; False: a list with one per mesh instance.

    Returns
    -------
    LoadedMesh, or list of LoadedMesh when ``flatten`` is False.

    Raises
    ------
    InputError
        The file is missing or unreadable, has an unsupported suffix, cannot be parsed,
        holds no faces (empty, or a point cloud), or has non-finite coordinates.
    """
    import trimesh

    src = Path(path)
    if not src.exists():
        raise InputError(src, "file", "does not exist", "a readable mesh file")
    if not src.is_file():
        raise InputError(src, "file", "is not a regular file", "a readable mesh file")
    suffix = src.suffix.lower()
    if suffix not in SUPPORTED:
        raise InputError(src, "file", f"unsupported suffix {src.suffix!r}",
                         "one of " + ", ".join(sorted(SUPPORTED)))
    try:
        with open(src, "rb") as fh:
            head = fh.read(1)
    except OSError as exc:
        raise InputError(src, "file", f"cannot be read ({exc.strerror})",
                         "a readable mesh file") from None
    if not head:
        raise InputError(src, "file", "is empty", "a mesh with triangle faces")
    try:
        if hasattr(trimesh, "load_scene"):  # trimesh ≥ 4.6
            scene = trimesh.load_scene(str(src), file_type=SUPPORTED[suffix], process=False)
        else:
            scene = trimesh.load(str(src), file_type=SUPPORTED[suffix], process=False,
                                 force="scene")
    except Exception as exc:  # noqa: BLE001 — trimesh raises many kinds for malformed files
        raise InputError(src, "file", f"cannot be parsed as {suffix[1:].upper()} "
                         f"({type(exc).__name__}: {exc})", "a valid mesh file") from None

    parts, skipped = _scene_parts(scene)
    if not parts:
        if skipped:
            raise InputError(src, "faces", "the file holds a point cloud or lines only",
                             "a mesh with triangle faces")
        raise InputError(src, "faces", "no triangle faces found (empty or unparsable file)",
                         "a mesh with triangle faces")
    textures = _TextureResolver(src, suffix)
    pieces = []
    for node, geom, transform in parts:
        pos, fcs, uv = _transformed_arrays(geom, transform)
        pieces.append((node, pos, fcs, uv, textures.lookup(geom)))

    extra = {"skipped_geometries": skipped} if skipped else {}
    if flatten:
        return _flatten(pieces, src, textures, extra)
    out = []
    for node, pos, fcs, uv, tex in pieces:
        rep = dict(extra)
        rep.update(textures.problems)
        out.append(_finish(pos, fcs, uv, tex, str(node), src, rep))
    return out


def load_mesh_arrays(positions, faces, uv=None, *, name: str = "mesh",
                     base_color_texture=None) -> LoadedMesh:
    """Build a repaired :class:`LoadedMesh` from in-memory arrays.

    Parameters
    ----------
    positions : (N, 3) array_like of float — vertex positions.
    faces : (M, 3) array_like of int — triangles.
    uv : (N, 2) array_like of float, optional — texture coordinates, glTF convention.
    name : str — a name for messages and the result.
    base_color_texture : Path or (H, W, C) uint8 array, optional — passed through.

    Returns
    -------
    LoadedMesh with ``source=None`` (welded, degenerate/duplicate faces dropped).

    Raises
    ------
    InputError
        Wrong shapes, indices out of range, non-finite values, no faces.
    """
    src = f"<arrays {name!r}>"
    try:
        pos = np.asarray(positions, dtype=np.float64)
    except (ValueError, TypeError):  # ragged or non-numeric
        raise InputError(src, "positions", "not a numeric (N, 3) array",
                         "an (N, 3) float array") from None
    try:
        fcs = np.asarray(faces)
    except ValueError:  # ragged lists
        raise InputError(src, "faces", "not a rectangular array", "an (M, 3) int array") from None
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise InputError(src, "positions", f"shape {pos.shape}", "an (N, 3) float array")
    if fcs.ndim != 2 or fcs.shape[1] != 3 or fcs.shape[0] == 0:
        raise InputError(src, "faces", f"shape {fcs.shape}", "an (M, 3) int array with M ≥ 1")
    if not np.issubdtype(fcs.dtype, np.integer) and (
            not np.all(np.isfinite(fcs)) or np.any(fcs != np.round(fcs))):
        raise InputError(src, "faces", "non-integer indices", "integer vertex indices")
    fcs = fcs.astype(np.int64)
    if fcs.min() < 0 or fcs.max() >= pos.shape[0]:
        raise InputError(src, "faces", f"indices in [{fcs.min()}, {fcs.max()}]",
                         f"indices in [0, {pos.shape[0]})")
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if uv.shape != (pos.shape[0], 2):
            raise InputError(src, "uv", f"shape {uv.shape}", f"({pos.shape[0]}, 2)")
    return _finish(pos, fcs, uv, base_color_texture, name, None, {}, label=src)


# --------------------------------------------------------------------------- repairs
def _finish(pos, fcs, uv, tex, name, src, extra, label=None) -> LoadedMesh:
    """Validate and repair one mesh's arrays; returns the LoadedMesh."""
    label = label if label is not None else str(src)
    bad = np.nonzero(~np.isfinite(pos).all(axis=1))[0]
    if bad.size:
        raise InputError(label, "positions", f"{bad.size} vertices have NaN or infinite "
                         f"coordinates (first: vertex {bad[0]})", "finite coordinates")
    if uv is not None:
        badu = np.nonzero(~np.isfinite(uv).all(axis=1))[0]
        if badu.size:
            raise InputError(label, "uv", f"{badu.size} texture coordinates are NaN or "
                             f"infinite (first: vertex {badu[0]})", "finite uv")
    if fcs.shape[0] == 0:
        raise InputError(label, "faces", "none", "at least one triangle")
    pos, fcs, uv, repairs = repair(pos, fcs, uv)
    if fcs.shape[0] == 0:
        raise InputError(label, "faces", "every face is degenerate (zero area or a repeated "
                         "vertex)", "at least one triangle with non-zero area")
    repairs.update(extra)
    return LoadedMesh(positions=pos, faces=fcs, uv=uv, base_color_texture=tex, name=name,
                      source=src, repairs=repairs)


def repair(positions: np.ndarray, faces: np.ndarray, uv: np.ndarray | None = None
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, dict[str, int]]:
    """Weld duplicate vertices, drop degenerate and duplicate faces and unused vertices.

    Parameters
    ----------
    positions : (N, 3) float64 — finite positions.
    faces : (M, 3) int64 — triangles.
    uv : (N, 2) float64 or None — when given, vertices are welded only where both the
        position and the uv agree (UV seams are kept).

    Returns
    -------
    positions (N', 3) float64, faces (M', 3) int64, uv (N', 2) or None, and the repair
    counts ``welded_vertices``, ``degenerate_faces``, ``duplicate_faces``,
    ``unused_vertices``.  A welded vertex keeps its first occurrence's exact values;
    surviving faces keep their order.
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    fcs = np.ascontiguousarray(faces, dtype=np.int64)
    size = _size(pos)
    # -- weld on a grid of WELD_TOL × size (and UV_WELD_TOL in uv)
    key = _quantize(pos, WELD_TOL * size)
    if uv is not None:
        key = np.column_stack([key, _quantize(uv, UV_WELD_TOL)])
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(first, kind="stable")  # new ids in order of first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    keep_v = first[order]
    welded = pos.shape[0] - keep_v.size
    pos = pos[keep_v]
    uv = None if uv is None else np.ascontiguousarray(uv[keep_v], dtype=np.float64)
    fcs = rank[inverse][fcs]
    # -- degenerate faces: a repeated index or (near-)zero area
    rep = (fcs[:, 0] == fcs[:, 1]) | (fcs[:, 1] == fcs[:, 2]) | (fcs[:, 0] == fcs[:, 2])
    p = pos[fcs]
    area = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    degen = rep | (area <= AREA_TOL * size * size)
    fcs = fcs[~degen]
    # -- duplicate faces: the same three vertices (either winding); keep the first
    dup = np.zeros(fcs.shape[0], bool)
    if fcs.shape[0]:
        _, firstf = np.unique(np.sort(fcs, axis=1), axis=0, return_index=True)
        dup[:] = True
        dup[firstf] = False
        fcs = fcs[~dup]
    # -- unused vertices
    used = np.zeros(pos.shape[0], bool)
    used[fcs.ravel()] = True
    remap = np.cumsum(used) - 1
    unused = int((~used).sum())
    pos = pos[used]
    uv = None if uv is None else uv[used]
    fcs = remap[fcs].astype(np.int64)
    repairs = {"welded_vertices": int(welded), "degenerate_faces": int(degen.sum()),
               "duplicate_faces": int(dup.sum()), "unused_vertices": unused}
    return pos, fcs, uv, repairs


def _quantize(x: np.ndarray, step: float) -> np.ndarray:
    """Grid cell (int64) of every row of x, cells ``step`` wide from the minimum corner
    (coarser only when the range would not fit 2**52 cells)."""
    if x.shape[0] == 0:
        return np.zeros(x.shape, np.int64)
    lo = x.min(axis=0)
    step = max(step, float(np.ptp(x, axis=0).max()) / 2.0**52)
    return np.round((x - lo) / step).astype(np.int64)


def _size(pos: np.ndarray) -> float:
    """Largest bounding-box extent (1 for a point-sized mesh)."""
    if pos.shape[0] == 0:
        return 1.0
    ext = float(np.ptp(pos, axis=0).max())
    return ext if ext > 0 else 1.0


# --------------------------------------------------------------------------- scenes
def _scene_parts(scene) -> tuple[list, int]:
    """[(node name, Trimesh, 4×4 transform)] for every mesh instance; count of others."""
    import trimesh

    parts, skipped = [], 0
    for node in scene.graph.nodes_geometry:
        transform, gname = scene.graph[node]
        geom = scene.geometry.get(gname)
        if isinstance(geom, trimesh.Trimesh) and len(geom.faces) > 0:
            parts.append((node, geom, np.asarray(transform, dtype=np.float64)))
        else:
            skipped += 1
    return parts, skipped


def _transformed_arrays(geom, transform: np.ndarray):
    """Positions (transform applied), faces (flipped under mirroring), uv (glTF) or None."""
    pos = np.asarray(geom.vertices, dtype=np.float64)
    fcs = np.asarray(geom.faces, dtype=np.int64)
    if not np.allclose(transform, np.eye(4)):
        pos = pos @ transform[:3, :3].T + transform[:3, 3]
        if np.linalg.det(transform[:3, :3]) < 0:
            fcs = fcs[:, ::-1]
    uv = getattr(geom.visual, "uv", None)
    if uv is not None:
        uv = np.asarray(uv, dtype=np.float64)
        if uv.shape != (pos.shape[0], 2):
            uv = None
        else:
            uv = np.column_stack([uv[:, 0], 1.0 - uv[:, 1]])  # trimesh stores v up
    return np.ascontiguousarray(pos), np.ascontiguousarray(fcs), uv


def _flatten(pieces, src: Path, textures: _TextureResolver, extra: dict) -> LoadedMesh:
    """Merge mesh instances into one LoadedMesh (UVs only when every part has them)."""
    all_uv = all(p[3] is not None for p in pieces)
    offset, P, F, U = 0, [], [], []
    for _, pos, fcs, uv, _ in pieces:
        P.append(pos)
        F.append(fcs + offset)
        U.append(uv)
        offset += pos.shape[0]
    rep = dict(extra)
    rep.update(textures.problems)
    dropped = sum(u is not None for u in U) if not all_uv else 0
    if dropped:
        rep["dropped_uvs"] = dropped
    tex_list = [p[4] for p in pieces if p[4] is not None] if all_uv else []
    tex = tex_list[0] if tex_list else None
    distinct = []
    for t in tex_list:
        if not any(_same_texture(t, d) for d in distinct):
            distinct.append(t)
    if len(distinct) > 1:
        rep["extra_textures"] = len(distinct) - 1
    uv = np.concatenate(U) if all_uv else None
    return _finish(np.concatenate(P), np.concatenate(F), uv, tex, src.stem, src, rep)


def _same_texture(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return a is b
    return Path(a) == Path(b)


# --------------------------------------------------------------------------- textures
class _TextureResolver:
    """Find the base-colour texture of each trimesh geometry of one file.

    trimesh decodes images only when Pillow is installed, so the texture is looked up
    here from the file itself: OBJ ``mtllib``/``map_Kd``, PLY ``comment TextureFile``,
    glTF ``materials[i].pbrMetallicRoughness.baseColorTexture`` (by material name).
    """

    def __init__(self, src: Path, suffix: str):
        self.src = src
        self.suffix = suffix
        self.problems: dict[str, int] = {}
        self._cache: dict = {}
        self._by_material: dict[str, object] | None = None
        self._single: object = None

    def lookup(self, geom):
        if self._by_material is None:
            self._by_material = {}
            try:
                if self.suffix == ".obj":
                    self._index_obj()
                elif self.suffix == ".ply":
                    self._index_ply()
                elif self.suffix in (".gltf", ".glb"):
                    self._index_gltf()
            except (OSError, ValueError, KeyError, IndexError, TypeError, struct.error):
                self.problems["missing_textures"] = self.problems.get("missing_textures", 0) + 1
        mat = getattr(getattr(geom, "visual", None), "material", None)
        name = getattr(mat, "name", None)
        ref = self._by_material.get(name, self._single) if name is not None else self._single
        return self._resolve(ref)

    # -- references are ("path", Path) or ("image", gltf image index)
    def _resolve(self, ref):
        if ref is None:
            return None
        if ref in self._cache:
            return self._cache[ref]
        kind, value = ref
        out = None
        if kind == "path":
            out = value if value.is_file() else None
        elif kind == "image":
            out = self._decode_gltf_image(value)
        if out is None:
            self.problems["missing_textures"] = self.problems.get("missing_textures", 0) + 1
        self._cache[ref] = out
        return out

    def _index_obj(self):
        text = self.src.read_text(errors="replace")
        refs = []
        for line in text.splitlines():
            if line.startswith("mtllib"):
                rest = line[6:].strip()
                # one name that may contain spaces, else several names
                refs += [rest] if (self.src.parent / rest).is_file() else rest.split()
        for ref in refs:
            mtl = self.src.parent / ref
            if not mtl.is_file():
                continue
            current = None
            for line in mtl.read_text(errors="replace").splitlines():
                s = line.strip()
                if s.startswith("newmtl"):
                    current = s[6:].strip()
                elif s.lower().startswith("map_kd") and current is not None:
                    fname = _strip_map_options(s[6:].strip())
                    if fname:
                        self._by_material[current] = ("path", (mtl.parent / fname))
        if len(set(self._by_material.values())) == 1:
            self._single = next(iter(self._by_material.values()))

    def _index_ply(self):
        with open(self.src, "rb") as fh:
            header = fh.read(65536).split(b"end_header", 1)[0].decode("latin-1")
        for line in header.splitlines():
            m = re.match(r"\s*comment\s+TextureFile\s+(.+?)\s*$", line)
            if m:
                self._single = ("path", self.src.parent / m.group(1))
                break

    def _index_gltf(self):
        self._gltf, self._bin = _read_gltf(self.src)
        mats = self._gltf.get("materials", [])
        texs = self._gltf.get("textures", [])
        refs = {}
        for i, mat in enumerate(mats):
            info = mat.get("pbrMetallicRoughness", {}).get("baseColorTexture")
            if info is None:
                continue
            source = texs[info["index"]].get("source")
            if source is None:
                continue
            refs.setdefault(mat.get("name", f"material_{i}"), ("image", int(source)))
        self._by_material = refs
        if len(set(refs.values())) == 1:
            self._single = next(iter(refs.values()))

    def _decode_gltf_image(self, index: int):
        img = self._gltf["images"][index]
        if "uri" in img and not img["uri"].startswith("data:"):
            return self.src.parent / unquote(img["uri"])
        if "uri" in img:
            header, payload = img["uri"].split(",", 1)
            data = base64.b64decode(payload)
            mime = header[5:].split(";")[0]
        else:
            view = self._gltf["bufferViews"][img["bufferView"]]
            buf = self._buffer(view["buffer"])
            start = view.get("byteOffset", 0)
            data = buf[start:start + view["byteLength"]]
            mime = img.get("mimeType", "image/png")
        return decode_image_bytes(data, ".jpg" if "jpeg" in mime else ".png")

    def _buffer(self, index: int) -> bytes:
        b = self._gltf["buffers"][index]
        uri = b.get("uri")
        if uri is None:
            return self._bin
        if uri.startswith("data:"):
            return base64.b64decode(uri.split(",", 1)[1])
        return (self.src.parent / unquote(uri)).read_bytes()


def _strip_map_options(rest: str) -> str:
    """The file name of an MTL ``map_*`` statement (options such as ``-s 1 1 1`` removed;
    the name may contain spaces)."""
    nargs = {"-blendu": 1, "-blendv": 1, "-bm": 1, "-boost": 1, "-cc": 1, "-clamp": 1,
             "-imfchan": 1, "-mm": 2, "-o": 3, "-s": 3, "-t": 3, "-texres": 1, "-type": 1}
    tokens = rest.split(" ")
    i = 0
    while i < len(tokens) and tokens[i].startswith("-") and tokens[i] in nargs:
        n = nargs[tokens[i]]
        i += 1
        taken = 0
        while taken < n and i < len(tokens):  # -o/-s/-t take 1 to 3 numbers
            try:
                float(tokens[i])
            except ValueError:
                break
            i += 1
            taken += 1
    return " ".join(tokens[i:]).strip()


def _read_gltf(path: Path) -> tuple[dict, bytes]:
    """The JSON document and binary chunk (b'' for .gltf) of a glTF file."""
    data = path.read_bytes()
    if data[:4] != b"glTF":
        return json.loads(data.decode("utf-8")), b""
    offset, doc, binary = 12, None, b""
    while offset + 8 <= len(data):
        length, kind = struct.unpack_from("<II", data, offset)
        chunk = data[offset + 8: offset + 8 + length]
        if kind == 0x4E4F534A:  # JSON
            doc = json.loads(chunk.decode("utf-8"))
        elif kind == 0x004E4942:  # BIN
            binary = chunk
        offset += 8 + length
    if doc is None:
        raise ValueError("GLB without a JSON chunk")
    return doc, binary


def decode_image_bytes(data: bytes, suffix: str = ".png") -> np.ndarray | None:
    """Decode an encoded image (PNG/JPEG bytes) into (H, W, C) uint8 with OpenImageIO.

    Returns None when it cannot be decoded.
    """
    import OpenImageIO as oiio

    fd, tmp = tempfile.mkstemp(suffix=suffix)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        buf = oiio.ImageBuf(tmp)
        if buf.has_error:
            return None
        px = buf.get_pixels(oiio.UINT8)
        if px is None or px.size == 0:
            return None
        px = np.asarray(px, dtype=np.uint8)
        if px.ndim == 2:
            px = px[:, :, None]
        return np.ascontiguousarray(px)
    finally:
        os.unlink(tmp)
