"""What the writers serialise: an :class:`AssetPackage` — the output mesh, its material
textures and data maps (as arrays with their file names, encodings and colour spaces),
the crack graph and metadata.

The package is checked once, when it is made (:meth:`AssetPackage.__post_init__`): shapes,
finiteness, index ranges, unit normals and tangents with handedness ±1, 8-bit PNG
textures in the material slots, distinct file names, JSON-ready extras.  The glTF and USD
writers (:mod:`baker.formats`) trust it and import neither ``sim`` nor moderngl: gather →
format objects → serialise.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from baker.pipeline.meshcheck import checked_mesh

#: Normals and tangents must have unit length to within this (relative) before the
#: writers renormalise them: larger deviations mean a caller bug, not rounding.
UNIT_TOLERANCE = 1e-3
#: Handedness w must lie this close to ±1 (the writers snap it).
HANDEDNESS_TOLERANCE = 1e-3
#: Reserved keys of ``extras`` (the glTF writer's own ``extras.crackbake`` entries).
RESERVED_EXTRAS = ("data_maps", "height", "normal_green_down")
#: Encodings and colour spaces a :class:`Texture` may have (:mod:`baker.formats.images`).
ENCODINGS = {"png8": ".png", "png16": ".png", "exr": ".exr"}
COLORSPACES = ("sRGB", "linear", "raw")


@dataclass(frozen=True, eq=False)
class Texture:
    """One image the asset ships.

    Attributes
    ----------
    file : file name beside the asset (e.g. ``"mud_BaseColor.png"``; the profile names it).
    pixels : (H, W, C) float32, 1 ≤ C ≤ 4 — the texel values as stored (in [0, 1] for PNG).
    encoding : "png8", "png16" or "exr" (the file's suffix must match).
    colorspace : "sRGB" (colour) or "linear" / "raw" (data), as
        :func:`baker.formats.images.write_image` takes it.
    role : what the manifest calls it ("base colour", "crack mask", …).
    """

    file: str
    pixels: np.ndarray
    encoding: str
    colorspace: str
    role: str

    def __post_init__(self):
        f = self.file
        if not isinstance(f, str) or not f or "/" in f or "\\" in f or f.startswith("."):
            raise ValueError(f"Texture.file: expected a plain file name, got {f!r}")
        if self.encoding not in ENCODINGS or not f.lower().endswith(ENCODINGS[self.encoding]):
            raise ValueError(f"{f}: encoding: expected one of {list(ENCODINGS)} matching the "
                             f"file's suffix, got {self.encoding!r}")
        if self.colorspace not in COLORSPACES:
            raise ValueError(f"{f}: colorspace: expected one of {COLORSPACES}, "
                             f"got {self.colorspace!r}")
        px = np.asarray(self.pixels)
        if px.ndim != 3 or min(px.shape[:2]) < 1 or not 1 <= px.shape[2] <= 4:
            raise ValueError(f"{f}: pixels: expected an (H, W, C) array with 1 ≤ C ≤ 4, "
                             f"got shape {px.shape}")
        if not np.all(np.isfinite(px)):
            raise ValueError(f"{f}: pixels: expected finite values, found NaN or inf")

    @property
    def manifest_colorspace(self) -> str:
        """``"sRGB"`` for colour textures, ``"raw"`` for data (how a reader must take it)."""
        return "sRGB" if self.colorspace == "sRGB" else "raw"


@dataclass(frozen=True)
class MaterialMaps:
    """Textures of the PBR material (all square, 8-bit PNG unless noted).

    base_color : sRGB colour.  normal : linear tangent-space normal, +Y green ("OpenGL")
    unless ``normal_green_down`` (DirectX).  orm : linear, R = occlusion, G = roughness,
    B = metallic.  height : linear 16-bit PNG or EXR, or None; a texel value ``x`` means a
    displacement ``height_offset + x · height_scale`` mesh units along the normal.
    """

    base_color: Texture
    normal: Texture
    orm: Texture
    height: Texture | None = None
    height_scale: float = 0.0
    height_offset: float = 0.0
    normal_green_down: bool = False


@dataclass(frozen=True, eq=False)
class CrackGraph:
    """The crack network on the output surface (the curves the writers draw and
    ``cracks.json`` records).

    Attributes
    ----------
    points : (P, 3) float64 crack vertices on the output surface (mesh units).
    uv : (P, 2) float64 their texture coordinates (glTF convention).
    edges : (E, 2) int64 segments between points.
    boundary : (P,) "fixed", "free" or "" (interior) per point.
    birth_event : (E,) 1-based event that created each edge.
    birth_time : (E,) normalised birth time in [0, 1].
    pass_index : (E,) simulation pass of each edge.
    opening : (E,) gap width (mesh units; 0 for thin-line cracks).
    events : number of crack events of the run.
    period : (Lx, Ly) for a tileable material, else None.  The graph is then periodic and
        in tile coordinates: points in [0, Lx) × [0, Ly) (third coordinate the height
        above the tile), UVs in [0, 1), and ``wrap`` (E, 2) int the whole tiles to add to
        an edge's second point to reach it from its first ((0, 0) unless the edge crosses
        the border).
    wrap : see ``period``; None without one.
    drawn : the curves the writers draw, (points (Q, 3), uv (Q, 2), edges (S, 2)), when
        they differ from the graph (a tile's graph drawn on its material sample), else
        None (see :meth:`curves`).
    """

    points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    boundary: np.ndarray = field(default_factory=lambda: np.zeros(0, "<U5"))
    birth_event: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    birth_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    pass_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    opening: np.ndarray = field(default_factory=lambda: np.zeros(0))
    events: int = 0
    period: tuple[float, float] | None = None
    wrap: np.ndarray | None = None
    drawn: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    def curves(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(points, uv, edges) of the curves to draw: ``drawn``, or the graph itself."""
        return self.drawn if self.drawn is not None else (self.points, self.uv, self.edges)

    def __post_init__(self):
        edges = np.asarray(self.edges)
        if edges.ndim != 2 or edges.shape[1] != 2:
            raise ValueError(f"cracks.edges: expected an (E, 2) int array, got shape {edges.shape}")
        if edges.size and not np.issubdtype(edges.dtype, np.integer):
            raise ValueError(f"cracks.edges: expected integer point indices, got {edges.dtype}")
        points = _floats(self.points, (3,), None, "cracks.points")
        _floats(self.uv, (2,), len(points), "cracks.uv")
        if edges.size and (edges.min() < 0 or edges.max() >= len(points)):
            raise ValueError(f"cracks.edges: expected indices in [0, {len(points)}), "
                             f"got [{edges.min()}, {edges.max()}]")
        if len(self.boundary) != len(points):
            raise ValueError(f"cracks.boundary: expected {len(points)} entries (one per point)")
        for name in ("birth_event", "birth_time", "pass_index", "opening"):
            if len(getattr(self, name)) != len(edges):
                raise ValueError(f"cracks.{name}: expected {len(edges)} entries (one per edge)")
        object.__setattr__(self, "edges", np.ascontiguousarray(edges, dtype=np.int64))
        if (self.period is None) != (self.wrap is None):
            raise ValueError("cracks.wrap: expected wrap offsets exactly when a period is given")
        if self.wrap is not None and np.shape(self.wrap) != (len(edges), 2):
            raise ValueError(f"cracks.wrap: expected ({len(edges)}, 2) offsets, one per edge, "
                             f"got shape {np.shape(self.wrap)}")


@dataclass(frozen=True, eq=False)
class AssetPackage:
    """One asset to write (checked once, here).

    Attributes
    ----------
    name : asset name (node and prim names derive from it).
    file_stem : stem of the asset files (``<file_stem>.glb``; the profile names it).
    positions : (K, 3) float64 vertices (UV seams split), mesh units.
    normals : (K, 3) float64 unit vertex normals.
    tangents : (K, 4) float64 unit tangents with handedness w = ±1 (the frame the normal
        map was baked in; write it, never let a reader recompute it).
    uv : (K, 2) float64 texture coordinates, glTF convention ((0, 0) top-left, v down).
    faces : (M, 3) int64 counter-clockwise triangles.
    maps : the material's textures.
    data_maps : name → raw data map shipped beside the asset (depth, height, curl, crack
        age, cell id, crack mask, …), referenced from ``extras`` / custom data, never a
        material slot.
    cracks : the crack graph (curves and record).
    frames : time-lapse crack-mask frames shipped beside the asset (Fig. 14), if any.
    up_axis : "Y" or "Z"; meters_per_unit : float.
    extras : JSON-serialisable metadata (preset, seed, tool version, …).
    """

    name: str
    file_stem: str
    positions: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    maps: MaterialMaps
    data_maps: dict[str, Texture] = field(default_factory=dict)
    cracks: CrackGraph = field(default_factory=CrackGraph)
    frames: tuple[Texture, ...] = ()
    up_axis: str = "Y"
    meters_per_unit: float = 1.0
    extras: dict = field(default_factory=dict)

    def __post_init__(self):
        for what in ("name", "file_stem"):
            v = getattr(self, what)
            if not isinstance(v, str) or not v or "/" in v or "\\" in v:
                raise ValueError(f"{what}: expected a non-empty name without '/', got {v!r}")
        pos, faces = checked_mesh(self.positions, self.faces)
        k = len(pos)
        normals = _unit_rows(_floats(self.normals, (3,), k, "normals"), "normals")
        tan = _floats(self.tangents, (4,), k, "tangents")
        _unit_rows(tan[:, :3], "tangents[:, :3]")
        if not np.all(np.abs(np.abs(tan[:, 3]) - 1.0) <= HANDEDNESS_TOLERANCE):
            raise ValueError("tangents: expected handedness w = ±1 in column 3")
        _floats(self.uv, (2,), k, "uv")
        if k > 2**31 - 1:
            raise ValueError(f"positions: {k} vertices do not fit 32-bit indices")
        if self.up_axis not in ("Y", "Z"):
            raise ValueError(f"up_axis: expected 'Y' or 'Z', got {self.up_axis!r}")
        mpu = self.meters_per_unit
        if isinstance(mpu, bool) or not isinstance(mpu, (int, float)) or \
                not (math.isfinite(mpu) and mpu > 0):
            raise ValueError(f"meters_per_unit: expected a finite value > 0, got {mpu!r}")
        for name in ("height_scale", "height_offset"):
            if not math.isfinite(getattr(self.maps, name)):
                raise ValueError(f"maps.{name}: expected a finite value, "
                                 f"got {getattr(self.maps, name)!r}")
        for slot in ("base_color", "normal", "orm"):
            tex = getattr(self.maps, slot)
            if not isinstance(tex, Texture) or tex.encoding != "png8":
                raise ValueError(f"maps.{slot}: expected an 8-bit PNG Texture (glTF texture "
                                 f"slots take only 8-bit PNG or JPEG images), got "
                                 f"{getattr(tex, 'encoding', type(tex).__name__)!r}")
        if not isinstance(self.data_maps, dict) or not all(
                isinstance(n, str) and n and isinstance(t, Texture)
                for n, t in self.data_maps.items()):
            raise ValueError("data_maps: expected a dict of non-empty names → Texture")
        _check_extras(self.extras)
        owner: dict[str, Texture] = {}
        for tex in self.textures():
            other = owner.setdefault(tex.file, tex)
            if other is not tex:
                raise ValueError(f"{tex.file}: two different textures have this file name")
        object.__setattr__(self, "positions", pos)
        object.__setattr__(self, "faces", faces)
        object.__setattr__(self, "normals", normals)

    def textures(self) -> list[Texture]:
        """Every texture the asset ships, each once, in the order base colour, normal,
        ORM, height, data maps, frames."""
        out: list[Texture] = []
        m = self.maps
        for tex in (m.base_color, m.normal, m.orm, m.height, *self.data_maps.values(),
                    *self.frames):
            if tex is not None and not any(tex is t for t in out):
                out.append(tex)
        return out


def _floats(a, shape_tail: tuple[int, ...], rows: int | None, name: str) -> np.ndarray:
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


def _unit_rows(a: np.ndarray, name: str) -> np.ndarray:
    """``a`` unchanged, or ValueError when a row is far from unit length."""
    n = np.linalg.norm(a, axis=1)
    bad = ~(np.abs(n - 1.0) <= UNIT_TOLERANCE)   # NaN counts as bad
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name}: expected unit vectors, row {i} has length {n[i]!r} "
                         f"({int(bad.sum())} rows off by more than {UNIT_TOLERANCE})")
    return a


def _check_extras(extras) -> None:
    if not isinstance(extras, dict):
        raise TypeError(f"extras: expected a dict, got {type(extras).__name__}")
    clash = [k for k in RESERVED_EXTRAS if k in extras]
    if clash:
        raise ValueError(f"extras: keys {clash} are reserved for the exporter "
                         f"(reserved: {list(RESERVED_EXTRAS)})")
    try:
        json.dumps(extras, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"extras: expected JSON-serialisable values without NaN: {exc}") from exc
