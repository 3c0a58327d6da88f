"""Transfer of the input's own material into the output atlas (base colour, roughness,
metallic), for bakes that make a new atlas (without ``keep_uvs``).

Every texel of L's atlas stands for a point of L; the material there is the input's at
the same surface point: when L is the input's own surface (not simplified, the same faces
in the same order), the texel's face and barycentric coordinates are exact; when L was
simplified, the point's closest point on the input (:func:`baker.pipeline.lift.closest_points`)
gives them.  The face's material (:class:`baker.pipeline.load.InputMaterial`) is then
evaluated there as glTF does: base colour = factor × texture (sRGB decoded to linear)
sampled bilinearly through the input's UVs (``material_uv``, repeat wrapping: glTF's
default sampler), roughness and metallic = factor × the metallic-roughness texture's G
and B.  Faces without a material, and materials that say nothing about roughness or
metallic, are marked as such: the package uses the preset's values there
(:func:`baker.package.gather.gather`).

L is drawn at one sample per texel (``supersample=1``): each texel takes one face at its
centre, so face indices are never averaged; the result is padded like every map
(:func:`baker.pipeline.pad.dilate`), so sampling at chart borders reads the chart's own
material.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import pad, raster
from .lift import barycentric, closest_points


@dataclass(frozen=True)
class InputMaps:
    """The input's material in L's atlas (R, R) texel arrays, linear values.

    Attributes
    ----------
    base_color : (R, R, 3) float32 linear RGB (glTF: factor × decoded texture).
    has_color : (R, R) float32 1 where the surface has a material of the input, else 0
        (padding blends nothing: texels are 0 or 1).
    roughness, metallic : (R, R) float32 (0 where unknown).
    has_roughness, has_metallic : (R, R) float32 1 where the input's material gives it.
    """

    base_color: np.ndarray
    has_color: np.ndarray
    roughness: np.ndarray
    has_roughness: np.ndarray
    metallic: np.ndarray
    has_metallic: np.ndarray


def srgb_to_linear(c) -> np.ndarray:
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def sample_bilinear(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear samples (K, C) of an (H, W, C) image at glTF ``uv`` (K, 2) ((0, 0) the
    image's top-left corner, v down; texel centres at half-integers), repeat wrapping."""
    img = np.asarray(image, np.float64)
    if img.ndim == 2:
        img = img[..., None]
    h, w = img.shape[:2]
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    x0 = x0.astype(np.int64) % w
    y0 = y0.astype(np.int64) % h
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    top = img[y0, x0] * (1 - fx) + img[y0, x1] * fx
    bottom = img[y1, x0] * (1 - fx) + img[y1, x1] * fx
    return top * (1 - fy) + bottom * fy


def _image(tex) -> np.ndarray | None:
    """An InputMaterial texture as (H, W, C) values in [0, 1] (None when absent)."""
    if tex is None:
        return None
    if isinstance(tex, (str, Path)):
        from baker.formats.images import read_image

        tex = read_image(tex)[0]
    a = np.asarray(tex, np.float64)
    return a / 255.0 if a.dtype.kind in "ui" or a.max() > 1.0 + 1e-6 else a


#: Where a material's base colour came from (the manifest's ``base_color`` entries).
SOURCES = ("input texture", "input factor", "preset")


def base_color_sources(mesh, settings) -> tuple[dict, ...]:
    """Where the bake's base colour comes from, per material of ``mesh``:
    ``{"material": name, "faces": count, "source": one of SOURCES}`` in the file's order,
    then ``{"material": None, ...}`` for faces without a material (or for every face
    when the input has none).

    ``preset_colors`` → the preset everywhere.  ``keep_uvs``: the input's own
    base-colour texture (the file's first) for every face where it has one, else the
    preset.  A new atlas (:func:`transfer_material`): a material with a base-colour
    texture and UVs on its faces → "input texture", else its factor → "input factor";
    faces without a material → the preset.
    """
    F = int(mesh.faces.shape[0])
    mats = tuple(getattr(mesh, "materials", ()) or ())
    fmat = getattr(mesh, "face_material", None)
    fmat = np.full(F, -1, np.int64) if fmat is None else np.asarray(fmat, np.int64)
    counts = np.bincount(fmat[fmat >= 0], minlength=len(mats)) if mats else np.zeros(0, int)
    none = int(np.count_nonzero(fmat < 0))
    if settings.preset_colors:
        every = "preset"
    elif settings.keep_uvs:
        every = "input texture" if mesh.base_color_texture is not None else "preset"
    else:
        every = None
    muv = getattr(mesh, "material_uv", None)
    out = []
    for k, mat in enumerate(mats):
        src = every
        if src is None:
            faces = mesh.faces[fmat == k]
            has_uv = muv is not None and bool(
                np.isfinite(np.asarray(muv)[faces]).all(axis=(1, 2)).any())
            src = "input texture" if mat.base_color_texture is not None and has_uv \
                else "input factor"
        out.append({"material": mat.name, "faces": int(counts[k]), "source": src})
    if none or not mats:
        out.append({"material": None, "faces": none if mats else F,
                    "source": every or "preset"})
    return tuple(out)


def texel_surface_points(L, resolution: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each texel's point on L and its L face, drawn at one sample per texel.

    Returns (points (R, R, 3) float64, face (R, R) int64, covered (R, R) bool)."""
    apos = L.positions[L.vmapping]
    tri = L.atlas_faces
    M = tri.shape[0]
    uv = L.uv[tri].reshape(-1, 2)
    attr = np.zeros((3 * M, 4), np.float32)
    attr[:, :3] = apos[tri].reshape(-1, 3)
    attr[:, 3] = np.repeat(np.arange(M, dtype=np.float32), 3)  # flat per face
    faces = np.arange(3 * M, dtype=np.int64).reshape(M, 3)
    ras = raster.rasterize(uv, attr, faces, resolution, supersample=1)
    covered = ras.coverage > 0
    face = np.rint(ras.values[..., 3]).astype(np.int64)
    # positions from the texel's own face (float64: the float32 raster is only the lookup)
    return ras.values[..., :3].astype(np.float64), face, covered


def transfer_material(L, mesh, simplified: bool, resolution: int,
                      padding_px: float) -> InputMaps | None:
    """The input's material in L's atlas (module notes), padded ``padding_px`` texels
    beyond the islands; None when the input has no material.

    Parameters
    ----------
    L : :class:`baker.pipeline.output_mesh.OutputMesh`.
    mesh : :class:`baker.pipeline.load.LoadedMesh` with ``materials``, ``face_material``
        and (for textures) ``material_uv``.
    simplified : whether L was simplified from the input (else its faces are the
        input's, in order).
    resolution : map size R.
    """
    mats = tuple(getattr(mesh, "materials", ()) or ())
    fmat = getattr(mesh, "face_material", None)
    if not mats or fmat is None or not np.any(np.asarray(fmat) >= 0):
        return None
    pts, lface, covered = texel_surface_points(L, resolution)
    q = pts[covered]
    V, F = mesh.positions, mesh.faces
    if simplified:
        cp, face, _ = closest_points(q, V, F)
    else:  # L's faces are the input's faces
        face = np.clip(lface[covered], 0, F.shape[0] - 1)
        cp = q
    T = V[F[face]]
    b = np.clip(barycentric(cp, T[:, 0], T[:, 1], T[:, 2]), 0.0, 1.0)
    b /= np.maximum(b.sum(axis=1, keepdims=True), 1e-300)
    m = np.asarray(fmat, np.int64)[face]
    muv = getattr(mesh, "material_uv", None)
    uv = None if muv is None else np.einsum("nk,nkd->nd", b, np.asarray(muv)[F[face]])

    n = q.shape[0]
    color = np.zeros((n, 3))
    has_c = np.zeros(n)
    rough, has_r = np.zeros(n), np.zeros(n)
    metal, has_m = np.zeros(n), np.zeros(n)
    for k, mat in enumerate(mats):
        sel = m == k
        if not sel.any():
            continue
        fac = np.asarray(mat.base_color_factor[:3], np.float64)
        c = np.tile(fac, (int(sel.sum()), 1))
        r = np.full(int(sel.sum()), np.nan if mat.roughness is None else float(mat.roughness))
        mt = np.full(int(sel.sum()), np.nan if mat.metallic is None else float(mat.metallic))
        if uv is not None:
            u = uv[sel]
            ok = np.all(np.isfinite(u), axis=1)
            img = _image(mat.base_color_texture)
            if img is not None and ok.any():
                s = sample_bilinear(img[..., :3] if img.shape[-1] >= 3 else
                                    np.repeat(img[..., :1], 3, axis=-1), u[ok])
                c[ok] = fac * srgb_to_linear(s)
            mr = _image(mat.metallic_roughness_texture)
            if mr is not None and mr.shape[-1] >= 3 and ok.any():
                s = sample_bilinear(mr[..., :3], u[ok])
                r[ok] = (1.0 if mat.roughness is None else mat.roughness) * s[:, 1]
                mt[ok] = (1.0 if mat.metallic is None else mat.metallic) * s[:, 2]
        color[sel], has_c[sel] = c, 1.0
        rough[sel], has_r[sel] = np.nan_to_num(r), np.isfinite(r)
        metal[sel], has_m[sel] = np.nan_to_num(mt), np.isfinite(mt)

    R = resolution
    full = np.zeros((R, R, 8), np.float32)
    full[covered] = np.column_stack([color, has_c, rough, has_r, metal, has_m])
    full = pad.dilate(full, covered.astype(np.float32), padding_px,
                      background=np.zeros(8, np.float32))
    return InputMaps(full[..., :3], full[..., 3], full[..., 4], full[..., 5], full[..., 6],
                     full[..., 7])
