"""Load a triangle mesh from disk (or from arrays) and repair what files commonly get wrong.

The baker's first step: OBJ, PLY, STL, OFF and glTF/GLB files are read with trimesh;
scenes are flattened with their node transforms; duplicate vertices are welded (STL
files are triangle soups), degenerate and duplicate faces are dropped, and every
repair is counted in :attr:`LoadedMesh.repairs` instead of being printed.

Conventions
-----------
* ``uv`` follows glTF: (0, 0) is the top-left corner of the image, u to the right,
  v *downward* — the same order as the texture's rows and as :mod:`baker.pipeline.unwrap`.
  OBJ/PLY files (and trimesh) store v upward; they are flipped here (v' = 1 − v).
* Repairs (:mod:`baker.pipeline.repair`): welding merges vertices whose positions (and,
  when the mesh has UVs, texture coordinates) agree to within a tolerance relative to the
  mesh's size, so UV seams survive; degenerate and duplicate faces and unused vertices are
  dropped; non-manifold edges are cut and every sheet is oriented consistently.  Each
  repair is counted in :attr:`LoadedMesh.repairs`.
* Materials (:class:`InputMaterial`) and base-colour textures are found by
  :mod:`baker.pipeline.input_textures`; every face knows its material
  (:attr:`LoadedMesh.face_material`), every vertex its part's UVs
  (:attr:`LoadedMesh.material_uv`), through every repair.
* Units: glTF files are in metres (``meters_per_unit`` 1.0); other formats do not say
  (None).
* Every error raised for bad input is an :class:`InputError` (a ``ValueError``) whose
  message names the file, the field or problem, and what was expected.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .input_textures import InputMaterial, TextureResolver
from .repair import REPAIR_KINDS, repair

__all__ = ["InputError", "InputMaterial", "LoadedMesh", "SUPPORTED", "load_mesh",
           "load_mesh_arrays"]

#: File suffixes read by :func:`load_mesh` (trimesh file types).
SUPPORTED = {".obj": "obj", ".ply": "ply", ".stl": "stl", ".off": "off", ".gltf": "gltf",
             ".glb": "glb"}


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
    base_color_texture : Path or (H, W, C) float32 ndarray in [0, 1] or None — the
        base-colour image: a path for a texture file next to the mesh (OBJ ``map_Kd``,
        PLY ``TextureFile``, glTF ``uri``), decoded pixels for an image embedded in a
        GLB/data URI.
    name : str — the file stem (flattened) or the node name (one mesh per node).
    source : Path or None — the file read (None for :func:`load_mesh_arrays`).
    repairs : dict[str, int] — counts of what was fixed, every kind of
        :data:`baker.pipeline.repair.REPAIR_KINDS` (``welded_vertices``,
        ``degenerate_faces``, ``duplicate_faces``, ``non_manifold_edges``,
        ``split_vertices``, ``flipped_faces``, ``unused_vertices``); and, when they
        happened, ``skipped_geometries`` (point clouds or paths next to meshes),
        ``dropped_uvs`` (parts whose UVs were dropped because another part had none),
        ``extra_textures`` (other textures ignored when flattening), ``missing_textures``
        (referenced texture files that do not exist or could not be decoded).
    materials : tuple of InputMaterial — every material the file's parts use, in
        first-use order.
    face_material : (M,) int64 or None — index into ``materials`` of each face, -1 where a
        face has none (None: built without material information).
    material_uv : (N, 2) float64 or None — every vertex's texture coordinates (glTF
        convention), NaN for vertices of parts without UVs; None when no part has UVs.
    surface_vertex : (N,) int64 or None — the vertex of the welded, edge-manifold surface
        each vertex belongs to (vertices apart only for a UV seam share one; None: each
        vertex is its own).  :meth:`surface` gives that mesh.
    meters_per_unit : float or None — the file's unit (glTF: 1.0), None when unknown.
    """

    positions: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    base_color_texture: Path | np.ndarray | None
    name: str
    source: Path | None
    repairs: dict[str, int] = field(default_factory=dict)
    materials: tuple[InputMaterial, ...] = ()
    face_material: np.ndarray | None = None
    material_uv: np.ndarray | None = None
    surface_vertex: np.ndarray | None = None
    meters_per_unit: float | None = None

    @property
    def n_vertices(self) -> int:
        return int(self.positions.shape[0])

    @property
    def n_faces(self) -> int:
        return int(self.faces.shape[0])

    def surface(self) -> tuple[np.ndarray, np.ndarray]:
        """The welded surface: positions (S, 3) and faces (M, 3) — the same faces in the
        same order, over :attr:`surface_vertex` (UV seams closed, sheets kept apart)."""
        if self.surface_vertex is None:
            return self.positions, self.faces
        sv = self.surface_vertex
        pos = np.zeros((int(sv.max()) + 1, 3))
        pos[sv] = self.positions
        return pos, sv[self.faces]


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
    textures = TextureResolver(src, suffix)
    pieces = []
    for node, geom, transform in parts:
        pos, fcs, uv = _transformed_arrays(geom, transform)
        pieces.append((node, pos, fcs, uv, textures.lookup(geom), textures.material(geom)))

    extra = {"skipped_geometries": skipped} if skipped else {}
    mpu = 1.0 if suffix in (".gltf", ".glb") else None  # glTF 2.0 §3.4: metres
    if flatten:
        return _flatten(pieces, src, textures, extra, mpu)
    out = []
    for node, pos, fcs, uv, tex, mat in pieces:
        rep = dict(extra)
        rep.update(textures.problems)
        fmat = np.full(fcs.shape[0], 0 if mat is not None else -1, np.int64)
        out.append(_finish(pos, fcs, uv, uv is not None, tex, (mat,) if mat else (), fmat,
                           str(node), src, rep, mpu=mpu))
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
    base_color_texture : Path or (H, W, C) array, optional — passed through.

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
    return _finish(pos, fcs, uv, uv is not None, base_color_texture, (),
                   np.full(fcs.shape[0], -1, np.int64), name, None, {}, label=src)


# --------------------------------------------------------------------------- repairs
def _finish(pos, fcs, muv, all_uv, tex, materials, fmat, name, src, extra, label=None,
            mpu=None) -> LoadedMesh:
    """Validate and repair one mesh's arrays; returns the LoadedMesh.

    ``muv`` (N, 2) or None: per-vertex UVs, NaN for vertices of parts without; ``all_uv``:
    every part has UVs (then ``muv`` is also the mesh's ``uv``); ``fmat`` (M,) material
    index of each face."""
    label = label if label is not None else str(src)
    bad = np.nonzero(~np.isfinite(pos).all(axis=1))[0]
    if bad.size:
        raise InputError(label, "positions", f"{bad.size} vertices have NaN or infinite "
                         f"coordinates (first: vertex {bad[0]})", "finite coordinates")
    if muv is not None and all_uv:
        badu = np.nonzero(~np.isfinite(muv).all(axis=1))[0]
        if badu.size:
            raise InputError(label, "uv", f"{badu.size} texture coordinates are NaN or "
                             f"infinite (first: vertex {badu[0]})", "finite uv")
    if fcs.shape[0] == 0:
        raise InputError(label, "faces", "none", "at least one triangle")
    r = repair(pos, fcs, muv)
    if r.faces.shape[0] == 0:
        raise InputError(label, "faces", "every face is degenerate (zero area or a repeated "
                         "vertex)", "at least one triangle with non-zero area")
    repairs = {k: r.repairs[k] for k in REPAIR_KINDS}
    repairs.update(extra)
    fm = np.asarray(fmat, np.int64)[r.face_index]
    # materials in first-use order over the surviving faces
    used, first = np.unique(fm[fm >= 0], return_index=True)
    order = used[np.argsort(first, kind="stable")]
    remap = np.full(len(materials) + 1, -1, np.int64)
    remap[order] = np.arange(order.size)
    return LoadedMesh(positions=r.positions, faces=r.faces, uv=r.uv if all_uv else None,
                      base_color_texture=tex, name=name, source=src, repairs=repairs,
                      materials=tuple(materials[i] for i in order), face_material=remap[fm],
                      material_uv=r.uv, surface_vertex=r.surface_vertex, meters_per_unit=mpu)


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


def _flatten(pieces, src: Path, textures: TextureResolver, extra: dict, mpu) -> LoadedMesh:
    """Merge mesh instances into one LoadedMesh (``uv`` only when every part has UVs;
    ``material_uv`` when any has; each part's faces keep its material)."""
    all_uv = all(p[3] is not None for p in pieces)
    any_uv = any(p[3] is not None for p in pieces)
    offset, P, F, U, FM, mats = 0, [], [], [], [], []
    for _, pos, fcs, uv, _, mat in pieces:
        P.append(pos)
        F.append(fcs + offset)
        U.append(uv if uv is not None else np.full((pos.shape[0], 2), np.nan))
        idx = -1
        if mat is not None:
            idx = next((i for i, m in enumerate(mats) if m is mat), len(mats))
            if idx == len(mats):
                mats.append(mat)
        FM.append(np.full(fcs.shape[0], idx, np.int64))
        offset += pos.shape[0]
    rep = dict(extra)
    rep.update(textures.problems)
    dropped = sum(p[3] is not None for p in pieces) if not all_uv else 0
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
    muv = np.concatenate(U) if any_uv else None
    return _finish(np.concatenate(P), np.concatenate(F), muv, all_uv, tex, mats,
                   np.concatenate(FM), src.stem, src, rep, mpu=mpu)


def _same_texture(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return a is b
    return Path(a) == Path(b)
