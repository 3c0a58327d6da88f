"""Engine profiles: the names of every file an asset ships, the normal-map convention and
the packing, together (docs/conventions.md, "naming").

The one table of every name is the README's "Profiles" table (a test checks it against
:data:`PROFILES`).  Every profile also writes the records ``<a>_cracks.json`` and
``<a>_manifest.json`` (not engine assets).  glTF's material always uses the ORM pack (its
occlusion and metallic-roughness slots); Unity's HDRP mask map is written in addition for
Unity.  A new profile is one more :class:`Profile` in :data:`PROFILES` and one more column
of that table.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Every name a profile gives, in the order of the table above.
KEYS = ("mesh", "base_color", "normal", "orm", "mask_map", "crack_mask", "depth", "height",
        "curl", "crack_age", "cell_id", "frame")
#: The data maps every asset ships beside its mesh (in this order).
DATA_MAPS = ("depth", "height", "curl", "crack_age", "cell_id", "crack_mask")


@dataclass(frozen=True)
class Profile:
    """One engine's names (``names``: key of :data:`KEYS` → pattern with ``{a}`` the
    asset name and, for frames, ``{k}`` the 1-based frame number; no suffix) and normal
    convention.  ``names["mask_map"]`` is None where the profile ships no mask map."""

    name: str
    normal_convention: str  # "opengl" | "directx"
    names: dict[str, str | None]

    @property
    def mask_map(self) -> bool:
        return self.names.get("mask_map") is not None

    def stem(self, key: str, asset: str, k: int = 0) -> str:
        """The file stem of ``key`` (one of :data:`KEYS`) for ``asset``."""
        pattern = self.names.get(key)
        if pattern is None:
            raise ValueError(f"profile {self.name}: ships no {key}")
        return pattern.format(a=asset, k=k)


def _names(mesh, base, normal, orm, mask_map, data, frame) -> dict[str, str | None]:
    return {"mesh": mesh, "base_color": base, "normal": normal, "orm": orm,
            "mask_map": mask_map, **dict(zip(DATA_MAPS, data)), "frame": frame}


_LOWER = ("{a}_depth", "{a}_height", "{a}_curl", "{a}_crack_age", "{a}_cell_id",
          "{a}_crack_mask")

PROFILES = {
    "khronos": Profile("khronos", "opengl", _names(
        "{a}", "{a}_BaseColor", "{a}_Normal", "{a}_OcclusionRoughnessMetallic", None, _LOWER,
        "{a}_frame_{k:03d}")),
    "unreal": Profile("unreal", "directx", _names(
        "SM_{a}", "T_{a}_D", "T_{a}_N", "T_{a}_ORM", None,
        ("T_{a}_Depth", "T_{a}_H", "T_{a}_Curl", "T_{a}_Age", "T_{a}_CellID", "T_{a}_Mask"),
        "T_{a}_Mask_F{k:03d}")),
    "unity": Profile("unity", "opengl", _names(
        "{a}", "{a}_BaseColor", "{a}_Normal", "{a}_OcclusionRoughnessMetallic", "{a}_MaskMap",
        ("{a}_Depth", "{a}_Height", "{a}_Curl", "{a}_CrackAge", "{a}_CellID", "{a}_CrackMask"),
        "{a}_Frame_{k:03d}")),
    "godot": Profile("godot", "opengl", _names(
        "{a}", "{a}_albedo", "{a}_normal", "{a}_orm", None, _LOWER, "{a}_frame_{k:03d}")),
}


def get_profile(name: str) -> Profile:
    """The profile called ``name`` (ValueError listing the known ones otherwise)."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(f"profile: expected one of {', '.join(PROFILES)}, got {name!r}") from None
