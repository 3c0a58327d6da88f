"""Gathering an asset package from a bake: a pure function of the in-memory
:class:`~baker.pipeline.bake.BakeResult` (nothing is read or written).

* material: the sRGB base colour (preset colours; the input's own material transferred
  into the atlas, ``BakeResult.material``; or, for ``keep_uvs``, the input's own texture —
  the crack colour composed over them by the crack mask), the ORM pack (R occlusion from the AO map, G roughness, B metal), the
  bake's normal map in the profile's convention (the green channel g → 1 − g when they
  differ, on the texels before quantising, as if baked in that convention: a flat normal
  stays (128, 128, 255)), Unity's HDRP mask map for that profile;
* data maps: depth, height, curl, crack age, cell id, crack mask — the bake's own texels;
* the crack graph (:mod:`.cracks`) and, on request, time-lapse frames (Fig. 14) replayed
  from the crack record (:func:`sim.frames`);
* every file named by the engine profile (:mod:`.profiles`).

Composed textures are made from the values the shipped maps *store*
(:func:`baker.formats.images.stored_values`), so the ORM's occlusion and the mask map's
detail mask equal the shipped AO and crack mask texel for texel.
"""

from __future__ import annotations

import numpy as np

from baker.formats.images import ENCODINGS, stored_values
from baker.pipeline.bake import BakeResult
from baker.pipeline.maps import BakedMap
from sim import frames as replay_frames

from .asset import AssetPackage, MaterialMaps, Texture
from .cracks import crack_graph
from .material import MaterialColors, compose_base_color, compose_mask_map, compose_orm, flip_green
from .profiles import DATA_MAPS, Profile, get_profile

#: Manifest roles of the material textures.
ROLES = {"base_color": "base colour", "normal": "normal", "orm": "occlusion-roughness-metallic",
         "mask_map": "HDRP mask map", "frame": "time-lapse frame"}
#: A frame shows the cracks born by its time; texel ages within this count as born.
FRAME_AGE_TOLERANCE = 1e-6


def _texture(profile: Profile, key: str, asset: str, pixels: np.ndarray, encoding: str,
             colorspace: str, role: str, k: int = 0) -> Texture:
    return Texture(profile.stem(key, asset, k) + ENCODINGS[encoding][0], pixels, encoding,
                   colorspace, role)


def _data_map(profile: Profile, asset: str, m: BakedMap) -> Texture:
    return _texture(profile, m.name, asset, m.texels, m.encoding, m.colorspace, m.spec.role)


def gather(result: BakeResult, *, profile: Profile | str = "khronos",
           colors: MaterialColors = MaterialColors(), base_color_texture: np.ndarray | None = None,
           frames: int = 0, up_axis: str = "Y", meters_per_unit: float = 1.0,
           extras: dict | None = None) -> AssetPackage:
    """The :class:`~baker.package.asset.AssetPackage` of a bake (see the module notes).

    Parameters
    ----------
    result : the bake.
    profile : an engine profile or its name (file names, normal convention, packing).
    colors : the preset's material colours.
    base_color_texture : the input's own base colour (H, W, C) in [0, 1] (or uint8), kept
        and darkened in the cracks — for ``keep_uvs`` bakes, so it lines up with the maps.
    frames : number of time-lapse frames to ship (0: none), evenly spaced in simulated time.
    up_axis, meters_per_unit : stage metadata.
    extras : JSON-ready metadata stored in the assets (preset, seed, tool version, …).
    """
    prof = get_profile(profile) if isinstance(profile, str) else profile
    a, maps = result.name, result.maps
    mask = stored_values(maps["crack_mask"].texels, "png8")[..., 0]
    ao = stored_values(maps["ao"].texels, "png8")[..., 0]
    own = None if base_color_texture is not None else result.material
    orm = compose_orm(ao, mask, colors, own)
    normal = maps["normal"].texels
    if result.settings.normal_convention != prof.normal_convention:
        normal = flip_green(normal)   # OpenGL ↔ DirectX, before quantising: flat stays 128
    data = {k: _data_map(prof, a, maps[k]) for k in DATA_MAPS}
    if prof.mask_map:
        data["mask_map"] = _texture(prof, "mask_map", a, compose_mask_map(orm, mask), "png8",
                                    "linear", ROLES["mask_map"])
    lo, hi = maps["height"].range or (0.0, 1.0)
    material = MaterialMaps(
        base_color=_texture(prof, "base_color", a, compose_base_color(
            mask, colors, base_color_texture, own), "png8", "sRGB", ROLES["base_color"]),
        normal=_texture(prof, "normal", a, normal, "png8", "linear", ROLES["normal"]),
        orm=_texture(prof, "orm", a, orm, "png8", "linear", ROLES["orm"]),
        height=data["height"], height_scale=hi - lo, height_offset=lo,
        normal_green_down=prof.normal_convention == "directx")
    L = result.L
    return AssetPackage(
        name=a, file_stem=prof.stem("mesh", a), positions=L.positions[L.vmapping],
        normals=L.frames.normals, tangents=L.frames.tangents, uv=L.uv, faces=L.atlas_faces,
        maps=material, data_maps=data, cracks=crack_graph(result),
        frames=time_lapse(result, prof, mask, frames), up_axis=up_axis,
        meters_per_unit=meters_per_unit, extras=dict(extras or {}))


def time_lapse(result: BakeResult, profile: Profile, mask: np.ndarray, n: int
               ) -> tuple[Texture, ...]:
    """``n`` crack-mask frames (Fig. 14): frame k keeps the crack texels whose crack (the
    crack-age map) was born by the k-th of ``n`` times evenly spaced in simulated
    time, replayed from the crack record (:func:`sim.frames`); the last frame is the
    crack mask."""
    if n <= 0:
        return ()
    res = result.sim
    t_max = float(res.crack_time.max()) if res.crack_time.size else 0.0
    age = result.maps["crack_age"].texels[..., 0]
    out = []
    for f in replay_frames(res, n, by="time"):
        cut = f.time / t_max if t_max > 0 else 0.0
        px = (mask * (age <= cut + FRAME_AGE_TOLERANCE))[..., None]
        out.append(_texture(profile, "frame", result.name, px, "png8", "linear",
                            ROLES["frame"], f.index + 1))
    return tuple(out)
