"""Serialising an asset package: the last step of a bake, and the only one that writes.

:func:`write_package` writes, into one folder: every texture of the package
(:func:`write_textures`, :mod:`.images`), the asset in each requested format through the
writer registered for its suffix (:data:`WRITERS`, the way trimesh registers exporters),
``<asset>_cracks.json`` and ``<asset>_manifest.json`` (:mod:`.records`).

A new format is one writer ``write(pkg, path) -> list[Path]`` (the asset's files, the
main one first; the package's textures are already beside ``path``) and one
:func:`register_writer` call.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from baker.package.asset import AssetPackage, Texture

from .images import write_image
from .records import write_cracks_json, write_manifest

Writer = Callable[[AssetPackage, Path], list[Path]]
#: File suffix → writer; the formats are these suffixes without the dot.
WRITERS: dict[str, Writer] = {}


def register_writer(suffix: str, writer: Writer) -> None:
    """Make ``writer`` the writer of files ending in ``suffix`` (e.g. ``".glb"``)."""
    if not suffix.startswith(".") or suffix != suffix.lower():
        raise ValueError(f"suffix: expected a lower-case '.ext', got {suffix!r}")
    WRITERS[suffix] = writer


def _gltf(pkg: AssetPackage, path: Path) -> list[Path]:
    from .gltf_write import write_gltf

    return write_gltf(pkg, path)


def _usd(pkg: AssetPackage, path: Path) -> list[Path]:
    from .usd_write import write_usd  # pxr is imported only when USD is written

    return write_usd(pkg, path)


for _suffix, _writer in ((".glb", _gltf), (".gltf", _gltf), (".usda", _usd), (".usdc", _usd),
                         (".usdz", _usd)):
    register_writer(_suffix, _writer)


def formats() -> tuple[str, ...]:
    """The formats there is a writer for (``"glb"``, ``"gltf"``, ``"usda"``, …)."""
    return tuple(s[1:] for s in WRITERS)


def check_formats(names: Sequence[str]) -> list[str]:
    """``names`` as a list, or ValueError naming the known formats."""
    names = list(names)
    bad = [f for f in names if "." + str(f) not in WRITERS]
    if bad or not names:
        raise ValueError(f"formats: expected some of {', '.join(formats())}, got {names}")
    return names


@dataclass(frozen=True)
class WrittenPackage:
    """``assets``: format → main file; ``files``: every file with (role, colour space);
    ``manifest``, ``cracks``: the two records."""

    assets: dict[str, Path]
    files: list[tuple[Path, str, str]]
    manifest: Path
    cracks: Path


def write_textures(pkg: AssetPackage, folder) -> dict[int, Path]:
    """Write every texture of ``pkg`` into ``folder`` under its file name; returns
    ``id(texture)`` → path.  Encoding dominates and OpenImageIO releases the GIL: two
    textures are written at a time."""
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)

    def put(t: Texture) -> Path:
        write_image(folder / t.file, t.pixels, t.encoding, t.colorspace)
        return folder / t.file

    textures = pkg.textures()
    with ThreadPoolExecutor(max_workers=2) as pool:
        paths = list(pool.map(put, textures))
    return {id(t): p for t, p in zip(textures, paths)}


def write_package(pkg: AssetPackage, out_dir, formats: Sequence[str] = ("glb",), *,
                  preset: str | None = None, seed: int = 0, tool_version: str = "",
                  extra: dict | None = None) -> WrittenPackage:
    """Write ``pkg`` into ``out_dir`` in every format, with its records (module notes).

    ``preset``, ``seed``, ``tool_version`` and ``extra`` (e.g. the profile) go into the
    manifest, which lists every file with its role, colour space, size and SHA-256.
    """
    names = check_formats(formats)
    out = Path(out_dir).resolve()
    paths = write_textures(pkg, out)
    entries: dict[Path, tuple[str, str]] = {}
    for t in pkg.textures():
        entries[paths[id(t)]] = (t.role, t.manifest_colorspace)
    assets: dict[str, Path] = {}
    for fmt in names:
        target = out / f"{pkg.file_stem}.{fmt}"
        for p in WRITERS[f".{fmt}"](pkg, target):
            p = Path(p).resolve()
            entries.setdefault(p, (f"{fmt} asset" if p == target else f"{fmt} part", "n/a"))
        assets[fmt] = target
    cracks = write_cracks_json(out / f"{pkg.name}_cracks.json", pkg)
    entries[cracks] = ("crack graph", "n/a")
    files = [(p, r, c) for p, (r, c) in entries.items()]
    manifest = write_manifest(out / f"{pkg.name}_manifest.json", files, preset=preset,
                              seed=seed, tool_version=tool_version,
                              extra={**(extra or {}), "formats": names})
    return WrittenPackage(assets, files, manifest, cracks)
