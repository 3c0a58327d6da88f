"""The batch manifest (TOML) read into frozen dataclasses (:mod:`baker.app.batch`).

    out = "baked"                 # relative to the manifest (run_batch(out=...) wins)
    formats = ["glb"]             # optional, default ["glb"]
    profile = "khronos"           # optional
    seed = 1                      # optional, default 1

    [[asset]]                     # no input: each preset's built-in asset
    presets = ["mud", "wood-grain"]

    [[asset]]
    input = "meshes/rock.obj"     # relative to the manifest
    name = "rock"                 # optional, default the file stem
    presets = ["mud", "my.toml"]  # names, or .toml paths relative to the manifest
    set = ["bake.resolution=256"] # optional per-entry overrides (as --set)
    seed = 7                      # optional
    meters_per_unit = 0.001       # optional: the file's unit (= set bake.meters_per_unit)

    [[asset]]                     # tileable materials (as `crackbake bake --tile`), no input
    presets = ["mud", "wood-grain"]
    tile = true

Every problem is a :class:`ManifestError` ``<file>: <key>: expected …, got …``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

from baker.formats.write import formats as known_formats
from baker.package.profiles import get_profile

_TOP_KEYS = ("out", "formats", "profile", "seed", "asset")
_ASSET_KEYS = ("input", "name", "presets", "set", "seed", "tile", "meters_per_unit")


class ManifestError(ValueError):
    """The batch manifest is invalid: ``<file>: <key>: <what is allowed>``."""


@dataclass(frozen=True)
class AssetEntry:
    """One ``[[asset]]`` table: ``input`` (absolute path or None for the built-in asset),
    ``name`` ("" for the default), ``presets`` (names or .toml paths as written),
    ``overrides``, ``seed`` and ``tile`` (bake tileable materials: no input)."""

    input: Path | None
    name: str
    presets: tuple[str, ...]
    overrides: tuple[str, ...]
    seed: int
    tile: bool = False


@dataclass(frozen=True)
class BatchManifest:
    """A validated manifest: ``path`` (resolved), ``out`` (as written, or None),
    ``formats``, ``profile`` and the asset entries."""

    path: Path
    out: str | None
    formats: tuple[str, ...]
    profile: str
    assets: tuple[AssetEntry, ...]


def _need(ok: bool, file: str, key: str, what: str, got) -> None:
    if not ok:
        raise ManifestError(f"{file}: {key}: expected {what}, got {got!r}")


def _str_list(v) -> bool:
    return isinstance(v, list) and all(isinstance(x, str) for x in v)


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def read_manifest(path) -> BatchManifest:
    """Read and validate a batch manifest (see the module notes)."""
    path = Path(path)
    shown = str(path)
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ManifestError(f"{shown}: does not exist") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ManifestError(f"{shown}: cannot be read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ManifestError(f"{shown}: invalid TOML ({e})") from None
    for k in doc:
        _need(k in _TOP_KEYS, shown, k, "one of the keys " + ", ".join(_TOP_KEYS), k)
    _need(isinstance(doc.get("out", ""), str), shown, "out", "a folder path", doc.get("out"))
    formats = doc.get("formats", ["glb"])
    names = known_formats()
    _need(_str_list(formats) and formats and all(f in names for f in formats), shown,
          "formats", "a non-empty list of " + ", ".join(names), formats)
    profile = doc.get("profile", "khronos")
    _need(isinstance(profile, str), shown, "profile", "a profile name", profile)
    try:
        get_profile(profile)
    except ValueError as e:
        raise ManifestError(f"{shown}: profile: {e}") from None
    _need(_int(doc.get("seed", 1)), shown, "seed", "an integer", doc.get("seed"))
    seed = int(doc.get("seed", 1))
    assets = doc.get("asset", [])
    _need(isinstance(assets, list) and assets and all(isinstance(a, dict) for a in assets),
          shown, "asset", "one or more [[asset]] tables", assets)
    base = path.resolve().parent
    entries = []
    for i, a in enumerate(assets):
        key = f"asset[{i}]"
        for k in a:
            _need(k in _ASSET_KEYS, shown, f"{key}.{k}", "one of the keys " +
                  ", ".join(_ASSET_KEYS), k)
        for k in ("input", "name"):
            _need(isinstance(a.get(k, ""), str), shown, f"{key}.{k}", "a string", a.get(k))
        _need(_str_list(a.get("presets")) and a["presets"], shown, f"{key}.presets",
              "a non-empty list of preset names or .toml paths", a.get("presets"))
        _need(_str_list(a.get("set", [])), shown, f"{key}.set", 'a list of "key=value" strings',
              a.get("set"))
        _need(_int(a.get("seed", seed)), shown, f"{key}.seed", "an integer", a.get("seed"))
        tile = a.get("tile", False)
        _need(isinstance(tile, bool), shown, f"{key}.tile", "true or false", tile)
        _need(not (tile and a.get("input")), shown, f"{key}.tile",
              "no input mesh with tile = true (a tile is its own domain)", a.get("input"))
        overrides = tuple(a.get("set", []))
        if "meters_per_unit" in a:  # the preset key bake.meters_per_unit, for this asset
            mpu = a["meters_per_unit"]
            _need(isinstance(mpu, (int, float)) and not isinstance(mpu, bool)
                  and math.isfinite(mpu) and mpu > 0, shown, f"{key}.meters_per_unit",
                  "a finite number > 0 (the input's unit in metres)", mpu)
            overrides += (f"bake.meters_per_unit={float(mpu)!r}",)
        entries.append(AssetEntry(base / a["input"] if a.get("input") else None,
                                  a.get("name", ""), tuple(a["presets"]),
                                  overrides, int(a.get("seed", seed)), tile))
    return BatchManifest(path.resolve(), doc.get("out"), tuple(formats), profile,
                         tuple(entries))
