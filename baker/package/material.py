"""The material a cracked asset ships: colours and surface response of the preset
(:class:`MaterialColors`) composed with the baked maps into the base colour, the ORM pack
and Unity's HDRP mask map (docs/conventions.md, "packing"), and the green-channel flip
between normal-map conventions.  Pure numpy on texel arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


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


def _levels_8bit(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(indices (H, W) uint8, the 256 levels k / 255 in ``mask``'s dtype) when every texel of
    ``mask`` is exactly one of them (a mask read back from its 8-bit file), else None."""
    levels = (np.arange(256) / 255.0).astype(mask.dtype)
    idx = np.rint(mask * 255.0).clip(0, 255).astype(np.uint8)
    return (idx, levels) if np.array_equal(levels[idx], mask) else None


def _preset_base_color(mask: np.ndarray, colors: MaterialColors) -> np.ndarray:
    """(…, 3) float32 sRGB: the preset's surface and crack colours blended by ``mask`` (…)
    in linear light (the same operations as :func:`compose_base_color`'s general path)."""
    m = mask[..., None].astype(np.float64)
    lin = (1 - m) * _to_linear(colors.surface) + m * _to_linear(colors.crack)
    return _to_srgb(lin).astype(np.float32)


def compose_base_color(mask: np.ndarray, colors: MaterialColors,
                       texture: np.ndarray | None = None, material=None) -> np.ndarray:
    """(R, R, 3) sRGB base colour: preset colours blended by the crack mask in linear
    light, or the input's own texture (sRGB, any size: resampled nearest to R²) darkened
    in the cracks.  ``material`` (:class:`baker.pipeline.material_transfer.InputMaps`):
    the input's own colour transferred into the atlas replaces the preset's surface
    colour where the input has one, and the crack colour is composed over it.

    The preset's colours alone depend on the mask only: an 8-bit mask (as shipped) is
    composed once per level and looked up (the sRGB power was most of a 2048² package)."""
    if texture is None and material is None:
        levels = _levels_8bit(mask)
        if levels is not None:  # one colour per mask level, looked up (exact: same numbers)
            return _preset_base_color(levels[1], colors)[levels[0]]
        return _preset_base_color(mask, colors)
    m = mask[..., None].astype(np.float64)
    if texture is None:
        surface = _to_linear(colors.surface)
        if material is not None:
            has = material.has_color[..., None].astype(np.float64)
            surface = has * material.base_color + (1 - has) * surface
        lin = (1 - m) * surface + m * _to_linear(colors.crack)
    else:
        tex = np.asarray(texture, np.float64)
        tex = tex / 255.0 if tex.max() > 1.0 else tex
        R = mask.shape[0]
        ys = (np.arange(R) * tex.shape[0] // R)
        xs = (np.arange(R) * tex.shape[1] // mask.shape[1])
        tex = tex[ys][:, xs, :3]
        lin = _to_linear(tex) * (1 - colors.crack_darkening * m)
    return _to_srgb(lin).astype(np.float32)


def compose_orm(ao: np.ndarray, mask: np.ndarray, colors: MaterialColors,
                material=None) -> np.ndarray:
    """(R, R, 3) linear ORM: R = occlusion, G = roughness (blended by the mask), B = metal.
    ``material`` (as for :func:`compose_base_color`): the input's roughness and metallic
    replace the preset's surface values where the input gives them; cracks keep the
    preset's crack roughness and metallic."""
    r_surf = np.full_like(ao, colors.roughness_surface, dtype=np.float64)
    metal = np.full_like(ao, colors.metallic, dtype=np.float64)
    if material is not None:
        hr, hm = material.has_roughness, material.has_metallic
        r_surf = hr * material.roughness + (1 - hr) * r_surf
        metal = (1 - mask) * (hm * material.metallic + (1 - hm) * metal) + mask * metal
    rough = (1 - mask) * r_surf + mask * colors.roughness_crack
    return np.stack([ao, rough, metal], axis=-1).astype(np.float32)


def compose_mask_map(orm: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(R, R, 4) Unity HDRP mask map from an ORM pack and the crack mask: R metallic,
    G occlusion, B detail mask (the crack mask), A smoothness (1 − roughness)."""
    return np.stack([orm[..., 2], orm[..., 0], mask, 1.0 - orm[..., 1]], axis=-1)


def flip_green(normal_texels: np.ndarray) -> np.ndarray:
    """Normal-map texels (n + 1) / 2 in the other convention (OpenGL +Y ↔ DirectX −Y): the
    green channel becomes 1 − g, i.e. n_y → −n_y.  Flip before quantising: 8 bits cannot
    hold 0.5, so flipping a stored 128 would give 127 where a bake in that convention
    gives 128."""
    n = np.array(normal_texels, np.float32, copy=True)
    n[..., 1] = 1.0 - n[..., 1]
    return n
