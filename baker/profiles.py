"""Engine naming profiles: file names, normal-map convention and packing together.

| profile | base colour | normal | packed | normal green |
| --- | --- | --- | --- | --- |
| khronos (default) | ``<a>_BaseColor`` | ``<a>_Normal`` | ``<a>_OcclusionRoughnessMetallic`` (R AO, G rough, B metal) | +Y (OpenGL) |
| unreal | ``T_<a>_D`` | ``T_<a>_N`` | ``T_<a>_ORM`` | −Y (DirectX) |
| unity | ``<a>_BaseColor`` | ``<a>_Normal`` | ``<a>_MaskMap`` (R metal, G AO, B detail mask, A smoothness) + the ORM for glTF | +Y |
| godot | ``<a>_albedo`` | ``<a>_normal`` | ``<a>_orm`` | +Y |

glTF's material always uses the ORM pack (its occlusion and metallic-roughness slots);
Unity's HDRP mask map is written in addition for the Unity profile.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Profile:
    name: str
    base_color: str
    normal: str
    orm: str
    mask_map: str | None
    normal_convention: str  # "opengl" | "directx"

    def file(self, pattern: str, asset: str) -> str:
        return pattern.format(a=asset) + ".png"


PROFILES = {
    "khronos": Profile("khronos", "{a}_BaseColor", "{a}_Normal", "{a}_OcclusionRoughnessMetallic",
                       None, "opengl"),
    "unreal": Profile("unreal", "T_{a}_D", "T_{a}_N", "T_{a}_ORM", None, "directx"),
    "unity": Profile("unity", "{a}_BaseColor", "{a}_Normal", "{a}_OcclusionRoughnessMetallic",
                     "{a}_MaskMap", "opengl"),
    "godot": Profile("godot", "{a}_albedo", "{a}_normal", "{a}_orm", None, "opengl"),
}


def get_profile(name: str) -> Profile:
    """The profile called ``name`` (ValueError listing the known ones otherwise)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"profile: expected one of {', '.join(PROFILES)}, got {name!r}") from None
