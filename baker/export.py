"""Packaging a bake: material images, glTF / USD files, ``cracks.json`` and
``manifest.json`` in one output folder (gather → format objects → serialise).

The writers themselves (:mod:`baker.export_gltf`, :mod:`baker.export_usd`) know nothing
of the simulation or of rendering: they serialise an :class:`~baker.package.AssetPackage`.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Sequence

import numpy as np

from .formats.records import write_cracks_json, write_manifest
from .package import MaterialColors, from_bake
from .profiles import get_profile

FORMATS = ("glb", "gltf", "usda", "usdc", "usdz")


def tool_version() -> str:
    try:
        return version("crackbake")
    except PackageNotFoundError:  # running from a source tree
        return "0+unknown"


@dataclass(frozen=True)
class ExportResult:
    """``assets``: format → main file; ``files``: every file with (role, colour space);
    ``manifest``, ``cracks``: the two records."""

    assets: dict[str, Path]
    files: list[tuple[Path, str, str]]
    manifest: Path
    cracks: Path


ROLES = {  # data map → (role, colour space)
    "depth": ("crack depth", "raw"), "height": ("height", "raw"), "curl": ("curl height", "raw"),
    "crack_age": ("crack age", "raw"), "cell_id": ("cell id", "raw"),
    "crack_mask": ("crack mask", "raw"), "mask_map": ("HDRP mask map", "raw"),
}


def texture_array(texture) -> np.ndarray | None:
    """An input's base-colour texture as an (H, W, C) array: arrays pass through, image
    files are read with OpenImageIO (sRGB values in [0, 1])."""
    if texture is None or isinstance(texture, np.ndarray):
        return texture
    from .formats.images import read_image

    return read_image(texture)[0]


def export_asset(result, out_dir, *, formats: Sequence[str] = ("glb",), profile: str = "khronos",
                 colors: MaterialColors = MaterialColors(), preset: str | None = None,
                 seed: int = 0, name: str | None = None,
                 base_color_texture=None, up_axis: str = "Y",
                 meters_per_unit: float = 1.0) -> ExportResult:
    """Write the asset of a bake in every requested format, plus the records.

    ``base_color_texture``: the input's own base colour (an array or an image file), kept
    and darkened in the cracks — with ``keep_uvs`` bakes, so it lines up with the maps.
    """
    bad = [f for f in formats if f not in FORMATS]
    if bad or not formats:
        raise ValueError(f"formats: expected some of {', '.join(FORMATS)}, got {list(formats)}")
    prof = get_profile(profile)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    extras = {"preset": preset, "seed": int(seed), "tool_version": tool_version(),
              "profile": prof.name}
    pkg = from_bake(result, out, profile=prof, colors=colors, name=name,
                    base_color_texture=texture_array(base_color_texture), up_axis=up_axis,
                    meters_per_unit=meters_per_unit, extras=extras)
    entries: dict[Path, tuple[str, str]] = {
        pkg.maps.base_color: ("base colour", "sRGB"), pkg.maps.normal: ("normal", "raw"),
        pkg.maps.orm: ("occlusion-roughness-metallic", "raw")}
    for key, p in pkg.data_maps.items():
        entries.setdefault(p, ROLES.get(key, (key, "raw")))
    assets: dict[str, Path] = {}
    for fmt in formats:
        target = out / f"{pkg.name}.{fmt}"
        if fmt in ("glb", "gltf"):
            from .formats.gltf_write import write_gltf

            written = write_gltf(pkg, target)
        else:
            from .formats.usd_write import write_usd

            written = write_usd(pkg, target)
        assets[fmt] = target
        for p in written:
            entries.setdefault(Path(p), (f"{fmt} asset" if Path(p) == target else f"{fmt} part",
                                         "n/a"))
    cracks = write_cracks_json(out / f"{pkg.name}_cracks.json", result, pkg)
    entries[cracks] = ("crack graph", "n/a")
    files = [(p, r, c) for p, (r, c) in entries.items()]
    manifest = write_manifest(out / f"{pkg.name}_manifest.json", files, preset=preset, seed=seed,
                              tool_version=extras["tool_version"],
                              extra={"profile": prof.name, "formats": list(formats)})
    return ExportResult(assets, files, manifest, cracks)


def write_frames(result, out: Path, name: str, n: int) -> list[Path]:
    """Time-lapse frames (Fig. 14): the crack mask with only the cracks born by frame k
    (crack age ≤ k / n), as 8-bit PNGs."""
    from .formats import images as textures

    mask = textures.read_image(result.files["crack_mask"])[0][..., 0]
    age = textures.read_image(result.files["crack_age"])[0][..., 0]
    paths = []
    for k in range(1, n + 1):
        p = out / f"{name}_frame_{k:03d}.png"
        textures.write_png8(p, (mask * (age <= k / n + 1e-6))[..., None], "linear")
        paths.append(p)
    return paths
