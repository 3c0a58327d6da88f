"""The public Python API: bake one asset, then write it — what ``crackbake bake`` and
``crackbake batch`` do, as two functions.

    from baker import bake_asset, write_asset

    baked = bake_asset("rock.obj", "mud", overrides=["bake.resolution=512"], seed=1)
    baked.result.maps["crack_mask"].texels          # every map, in memory
    written = write_asset(baked, "out/rock", formats=("glb", "usdz"), profile="unreal")
    written.assets["glb"], written.manifest

:func:`bake_asset` runs the pipeline (:func:`baker.pipeline.bake.bake`) and writes
nothing; :func:`write_asset` gathers the package (:func:`baker.package.gather.gather`)
and serialises it (:func:`baker.formats.write.write_package`) into a temporary folder
that is renamed into place when complete.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from baker.formats.atomic import folder_via_temp
from baker.formats.images import read_image
from baker.formats.write import WrittenPackage, check_formats, write_package
from baker.package.asset import AssetPackage
from baker.package.gather import gather
from baker.package.profiles import get_profile
from baker.pipeline.bake import BakeResult, bake
from baker.pipeline.load import LoadedMesh, load_mesh, load_mesh_arrays

from .builtin_assets import build_asset
from .preset_schema import Preset
from .presets import apply_overrides


def tool_version() -> str:
    """crackbake's installed version (``0+unknown`` from a source tree not installed)."""
    try:
        return version("crackbake")
    except PackageNotFoundError:
        return "0+unknown"


@dataclass(frozen=True)
class BakedAsset:
    """A bake and what it was made from: the in-memory ``result``, the resolved
    ``preset``, the ``seed`` and the input's own base-colour texture (kept with
    ``bake.keep_uvs``, else None)."""

    result: BakeResult
    preset: Preset
    seed: int
    base_color_texture: Path | np.ndarray | None = None

    @property
    def name(self) -> str:
        return self.result.name


@dataclass(frozen=True)
class WrittenAsset:
    """Where an asset was written: ``folder``, the ``package`` written and the files
    (:class:`~baker.formats.write.WrittenPackage`: assets by format, every file with its
    role, the manifest and cracks.json)."""

    folder: Path
    package: AssetPackage
    files: WrittenPackage

    @property
    def assets(self) -> dict[str, Path]:
        return self.files.assets

    @property
    def manifest(self) -> Path:
        return self.files.manifest


def _source(source) -> LoadedMesh | None:
    if source is None or isinstance(source, LoadedMesh):
        return source
    if isinstance(source, (str, os.PathLike)):
        return load_mesh(source)
    if isinstance(source, tuple) and len(source) in (2, 3):
        return load_mesh_arrays(*source)
    raise TypeError(f"source: expected a mesh path, a LoadedMesh, (positions, faces[, uv]) "
                    f"or None, got {type(source).__name__}")


class TileError(ValueError):
    """A tileable material cannot be made as asked: an input mesh was given, or the
    preset's stress field is not periodic (the message says which field and why)."""


def bake_asset(source=None, preset: str | Path | Preset = "mud", *,
               overrides: Sequence[str] = (), seed: int = 1, name: str | None = None,
               progress: Callable[[str, dict], None] | None = None,
               tile: bool = False, meters_per_unit: float | None = None) -> BakedAsset:
    """Bake one asset in memory.

    Parameters
    ----------
    source : a mesh file path, a :class:`~baker.pipeline.load.LoadedMesh`, a tuple
        ``(positions, faces)`` or ``(positions, faces, uv)`` of arrays, or None for the
        preset's built-in asset.
    preset : a built-in preset name, a preset file path, or a loaded Preset.
    overrides : ``"key=value"`` strings (dotted keys, TOML values), as ``--set``.
    seed : simulation seed (same input, preset and seed → same bytes).
    name : asset name (default: the file stem, or the preset's name for the built-in asset).
    progress : ``progress(stage, info)`` hook (:func:`baker.pipeline.bake.bake`).
    tile : bake a tileable material instead (:func:`baker.pipeline.tile.bake_tile`, the
        preset's ``[tile]`` table): no input mesh; the maps are of the tile and the asset
        is its 2 × 2 material sample.
    meters_per_unit : the input's unit in metres, replacing what the preset
        (``bake.meters_per_unit``) and the file say (glTF: 1.0; other formats: unknown,
        recorded as null and written as 1).

    Raises
    ------
    baker.app.preset_schema.PresetError
        For a bad preset or override (names the file and key).
    baker.pipeline.load.InputError
        For an unreadable mesh (names the file).
    TileError
        For ``tile`` with an input mesh, or a preset whose field is not periodic.
    """
    p = apply_overrides(preset, list(overrides)) if overrides or not isinstance(preset, Preset) \
        else preset
    if tile:
        return _bake_tile(source, p, seed, name, progress)
    mesh = _source(source)
    if mesh is None:
        mesh = build_asset(p.asset, p.asset_name)
    if meters_per_unit is not None:
        if not (np.isfinite(meters_per_unit) and meters_per_unit > 0):
            raise ValueError(f"meters_per_unit: expected a finite value > 0, got "
                             f"{meters_per_unit!r}")
        mesh = dataclasses.replace(mesh, meters_per_unit=float(meters_per_unit))
    settings = p.bake
    if meters_per_unit is not None:  # the argument wins over the preset's key
        settings = dataclasses.replace(settings, meters_per_unit=float(meters_per_unit))
    result = bake(mesh, passes=p.passes(), settings=settings, seed=seed, name=name,
                  fixed_selector=p.fixed_selector(), progress=progress)
    texture = mesh.base_color_texture if settings.keep_uvs and not settings.preset_colors \
        else None
    return BakedAsset(result, p, seed, texture)


def _bake_tile(source, p: Preset, seed: int, name: str | None, progress) -> BakedAsset:
    from baker.pipeline.tile import bake_tile

    if source is not None:
        raise TileError("--tile makes a tileable material on its own domain: it takes no "
                        "input mesh")
    why = p.tile_refusal()
    if why:
        raise TileError(why)
    result = bake_tile(passes=p.passes(), settings=p.bake, tile=p.tile, seed=seed,
                       name=name or p.asset_name, progress=progress)
    return BakedAsset(result, p, seed, None)


def package_asset(baked: BakedAsset, *, profile: str = "khronos", frames: int = 0) -> AssetPackage:
    """The asset package of a bake for an engine ``profile`` (pure; see
    :func:`baker.package.gather.gather`), with ``frames`` time-lapse frames."""
    prof = get_profile(profile)
    tex = baked.base_color_texture
    if tex is not None and not isinstance(tex, np.ndarray):
        tex = read_image(tex)[0]          # the input's texture file (sRGB values in [0, 1])
    extras = {"preset": baked.preset.name, "seed": int(baked.seed),
              "tool_version": tool_version(), "profile": prof.name}
    if baked.result.period is not None:  # a tileable material: its sample is 2 × 2 tiles
        extras["tile"] = {"period": [float(x) for x in baked.result.period], "copies": 2}
    mpu = baked.result.meters_per_unit
    return gather(baked.result, profile=prof, colors=baked.preset.colors,
                  base_color_texture=tex, frames=frames, extras=extras,
                  meters_per_unit=1.0 if mpu is None else mpu)


def input_record(result: BakeResult) -> dict:
    """What the manifest and ``--json`` say about the input: ``repairs`` (kind → count,
    the loader's :attr:`~baker.pipeline.load.LoadedMesh.repairs`), ``warnings``,
    ``meters_per_unit`` (``--meters-per-unit``, else the preset's ``bake.meters_per_unit``,
    else the file's; null when none says) and ``base_color``: per material, where the
    base colour came from (:attr:`~baker.pipeline.bake.BakeResult.base_color_sources`;
    the preset's built-in asset and tiles: one ``preset`` entry)."""
    sources = [dict(s) for s in result.base_color_sources] or [
        {"material": None, "faces": int(result.L.faces.shape[0]), "source": "preset"}]
    return {"repairs": {k: int(v) for k, v in sorted(result.repairs.items())},
            "warnings": list(result.warnings), "meters_per_unit": result.meters_per_unit,
            "base_color": sources}


def write_asset(baked: BakedAsset, dest, *, formats: Sequence[str] = ("glb",),
                profile: str = "khronos", frames: int = 0) -> WrittenAsset:
    """Write a bake into the folder ``dest``: its textures, the asset in every format,
    ``<asset>_cracks.json`` and ``<asset>_manifest.json``.

    The files are written into a hidden temporary folder beside ``dest``, renamed to
    ``dest`` when complete; a previous ``dest`` is replaced only then.
    """
    names = check_formats(formats)
    pkg = package_asset(baked, profile=profile, frames=frames)
    dest = Path(dest)
    with folder_via_temp(dest) as work:
        written = write_package(pkg, work, names, preset=baked.preset.name, seed=baked.seed,
                                tool_version=pkg.extras["tool_version"],
                                extra={"profile": pkg.extras["profile"],
                                       **input_record(baked.result)})
    final = dest.resolve()
    moved = WrittenPackage(
        assets={k: final / v.name for k, v in written.assets.items()},
        files=[(final / p.name, r, c) for p, r, c in written.files],
        manifest=final / written.manifest.name, cracks=final / written.cracks.name)
    return WrittenAsset(final, pkg, moved)
