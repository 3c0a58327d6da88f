"""What the exporters write: the output mesh with its material maps and crack curves.

The glTF and USD writers take an :class:`AssetPackage` and import neither ``sim`` nor
moderngl (STYLE.md §10: gather → format objects → serialise); :func:`from_bake` gathers one
from a bake.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class MaterialMaps:
    """Texture files of the PBR material (all square, 8-bit PNG unless noted).

    base_color : sRGB colour.  normal : linear tangent-space normal, +Y green ("OpenGL")
    unless ``normal_green_down`` (DirectX).  orm : linear, R = occlusion, G = roughness,
    B = metallic.  height : linear 16-bit PNG or EXR, or None; a texel value ``x`` means a
    displacement ``height_offset + x · height_scale`` mesh units along the normal.
    """

    base_color: Path
    normal: Path
    orm: Path
    height: Path | None = None
    height_scale: float = 0.0
    height_offset: float = 0.0
    normal_green_down: bool = False


@dataclass(frozen=True)
class AssetPackage:
    """One asset to export.

    Attributes
    ----------
    name : asset name (file stem, node and prim names are derived from it).
    positions : (K, 3) float64 vertices (UV seams split), mesh units.
    normals : (K, 3) float64 unit vertex normals.
    tangents : (K, 4) float64 unit tangents with handedness w = ±1 (the frame the normal
        map was baked in; write it, never let a reader recompute it).
    uv : (K, 2) float64 texture coordinates, glTF convention ((0, 0) top-left, v down).
    faces : (M, 3) int64 counter-clockwise triangles.
    maps : the material's textures.
    data_maps : name → file of raw data maps shipped beside the asset (depth, height, curl,
        crack age, cell id), referenced from ``extras`` / custom data, never a material slot.
    crack_points : (P, 3) float64 points of the crack curves on the output surface.
    crack_uv : (P, 2) float64 their texture coordinates.
    crack_edges : (E, 2) int64 segments between crack points.
    up_axis : "Y" or "Z"; meters_per_unit : float.
    extras : JSON-serialisable metadata (preset, seed, tool version, …).
    """

    name: str
    positions: np.ndarray
    normals: np.ndarray
    tangents: np.ndarray
    uv: np.ndarray
    faces: np.ndarray
    maps: MaterialMaps
    data_maps: dict[str, Path] = field(default_factory=dict)
    crack_points: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    crack_uv: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    crack_edges: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64))
    up_axis: str = "Y"
    meters_per_unit: float = 1.0
    extras: dict = field(default_factory=dict)


@dataclass(frozen=True)
class MaterialColors:
    """Colours and surface response of a cracked material (sRGB colours in [0, 1]).

    surface, crack : base colour outside and inside the cracks (the crack mask blends them
    in linear light).  roughness_surface, roughness_crack : glTF roughness.  metallic :
    constant metalness.  crack_darkening : with the input's own base-colour texture kept,
    multiply it by (1 − crack_darkening · mask) instead of replacing it.
    """

    surface: tuple[float, float, float] = (0.62, 0.48, 0.34)
    crack: tuple[float, float, float] = (0.16, 0.11, 0.07)
    roughness_surface: float = 0.85
    roughness_crack: float = 0.95
    metallic: float = 0.0
    crack_darkening: float = 0.75


def _to_linear(c):
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _to_srgb(c):
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)


def compose_base_color(mask: np.ndarray, colors: MaterialColors,
                       texture: np.ndarray | None = None) -> np.ndarray:
    """(R, R, 3) sRGB base colour: preset colours blended by the crack mask in linear
    light, or the input's own texture (sRGB, any size: resampled nearest to R²) darkened
    in the cracks."""
    m = mask[..., None].astype(np.float64)
    if texture is None:
        lin = (1 - m) * _to_linear(colors.surface) + m * _to_linear(colors.crack)
    else:
        tex = np.asarray(texture, np.float64)
        tex = tex / 255.0 if tex.max() > 1.0 else tex
        R = mask.shape[0]
        ys = (np.arange(R) * tex.shape[0] // R)
        xs = (np.arange(R) * tex.shape[1] // mask.shape[1])
        tex = tex[ys][:, xs, :3]
        lin = _to_linear(tex) * (1 - colors.crack_darkening * m)
    return _to_srgb(lin).astype(np.float32)


def compose_orm(ao: np.ndarray, mask: np.ndarray, colors: MaterialColors) -> np.ndarray:
    """(R, R, 3) linear ORM: R = occlusion, G = roughness (blended by the mask), B = metal."""
    rough = (1 - mask) * colors.roughness_surface + mask * colors.roughness_crack
    return np.stack([ao, rough, np.full_like(ao, colors.metallic)], axis=-1).astype(np.float32)


def crack_curves(result) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Crack curves of a bake on the output surface: (P, 3) points, (P, 2) UVs, (E, 2)
    segments.  Each crack root vertex is placed on L through the barycentric coordinates
    of one of its corners (so the curves lie on the exported mesh, not on the lifted
    simulation mesh)."""
    res, L = result.sim, result.L
    if res.crack_roots.shape[0] == 0:
        return np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2), np.int64)
    roots = np.unique(res.crack_roots)
    corner_face = np.full(res.positions.shape[0], -1, np.int64)
    corner_k = np.zeros(res.positions.shape[0], np.int64)
    for k in (2, 1, 0):  # any corner of the root's vertices will do: take one per root
        corner_face[res.vertex_root[res.faces[:, k]]] = np.arange(res.faces.shape[0])
        corner_k[res.vertex_root[res.faces[:, k]]] = k
    f, k = corner_face[roots], corner_k[roots]
    b = res.corner_bary[f, k]  # (P, 3)
    lf = res.face_param[f]
    pts = np.einsum("pj,pjd->pd", b, L.positions[L.faces[lf]])
    uv = np.einsum("pj,pjd->pd", b, L.uv[L.atlas_faces[lf]])
    index = np.searchsorted(roots, res.crack_roots)
    return pts, uv, index.astype(np.int64)


def from_bake(result, out_dir, *, profile=None, colors: MaterialColors = MaterialColors(),
              name: str | None = None, base_color_texture: np.ndarray | None = None,
              up_axis: str = "Y", meters_per_unit: float = 1.0, extras: dict | None = None
              ) -> AssetPackage:
    """Gather an :class:`AssetPackage` from a :class:`baker.bake.BakeResult`.

    Writes the material images the bake does not make itself — the sRGB base colour and
    the ORM pack (plus Unity's mask map for that profile) — named by the engine
    ``profile`` (:mod:`baker.profiles`, default Khronos) in ``out_dir``; the normal map is
    the bake's own, copied to the profile's name; the raw data maps are the bake's files.
    """
    from .formats import images as textures
    from .formats.atomic import copy_file
    from .profiles import PROFILES

    profile = profile or PROFILES["khronos"]
    out = Path(out_dir)
    files = result.files
    key = name or Path(files["crack_mask"]).name.rsplit("_crack_mask", 1)[0]
    mask = textures.read_image(files["crack_mask"])[0][..., 0]
    ao = textures.read_image(files["ao"])[0][..., 0]
    base = out / profile.file(profile.base_color, key)
    textures.write_png8(base, compose_base_color(mask, colors, base_color_texture), "sRGB")
    orm_img = compose_orm(ao, mask, colors)
    orm = out / profile.file(profile.orm, key)
    textures.write_png8(orm, orm_img, "linear")
    extra_files = {}
    if profile.mask_map:
        # HDRP mask map: R metallic, G occlusion, B detail mask (the crack mask), A smoothness
        mm = np.stack([orm_img[..., 2], orm_img[..., 0], mask, 1.0 - orm_img[..., 1]], axis=-1)
        extra_files["mask_map"] = out / profile.file(profile.mask_map, key)
        textures.write_png8(extra_files["mask_map"], mm, "linear")
    normal = out / profile.file(profile.normal, key)
    if result.settings.normal_convention != profile.normal_convention:
        n = textures.read_image(files["normal"])[0].copy()
        n[..., 1] = 1.0 - n[..., 1]  # OpenGL ↔ DirectX: the green channel flips exactly
        textures.write_png8(normal, n, "linear")
    elif Path(files["normal"]).resolve() != normal.resolve():
        copy_file(files["normal"], normal)
    lo, hi = result.ranges.get("height", (0.0, 1.0))
    L = result.L
    maps = MaterialMaps(base_color=base, normal=normal, orm=orm, height=out / Path(files["height"]).name,
                        height_scale=hi - lo, height_offset=lo,
                        normal_green_down=profile.normal_convention == "directx")
    data = {}
    for k in ("depth", "height", "curl", "crack_age", "cell_id", "crack_mask"):
        if k in files:  # ship the data maps in the asset's own folder
            src, dst = Path(files[k]), out / Path(files[k]).name
            if src.resolve() != dst.resolve():
                copy_file(src, dst)
            data[k] = dst
    data.update(extra_files)
    pts, uv, edges = crack_curves(result)
    return AssetPackage(
        name=key, positions=L.positions[L.vmapping], normals=L.frames.normals,
        tangents=L.frames.tangents, uv=L.uv, faces=L.atlas_faces, maps=maps, data_maps=data,
        crack_points=pts, crack_uv=uv, crack_edges=edges, up_axis=up_axis,
        meters_per_unit=meters_per_unit, extras=dict(extras or {}))
