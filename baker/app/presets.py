"""Material presets: TOML files that name an asset, simulation passes, stress fields, a
fixed boundary, bake settings and material colours (the schema: :mod:`.preset_schema`).

    preset = load_preset("mud")                        # a built-in preset
    preset = load_preset("my.toml")                    # a user file, by path
    preset = apply_overrides("mud", ["sim.alpha=0.5", "bake.resolution=512"])

The built-in presets are the data files of the top-level ``presets`` package (found with
:mod:`importlib.resources`, so an installed wheel has them too).  File layout (every
table optional; defaults are the dataclasses'):

* ``name``, ``description``, ``scale`` — strings; ``extends = "mud"`` (a built-in name or
  a path relative to the file) merges the parent's tables recursively, the child wins
  (arrays such as ``[[fields]]`` are replaced as a whole).
* ``[asset]`` — procedural default asset (:class:`~.builtin_assets.AssetSpec`).
* ``[sim]`` — :class:`sim.SimParams` fields.
* ``[[fields]]`` — ``type`` (see :data:`~.preset_schema.FIELD_TYPES`), that field's
  parameters, and an optional ``pass`` (index into the passes, default 0).
* ``[[passes]]`` — per pass: ``reset_stress`` (bool) and ``sim`` (an inline table of
  SimParams overrides on top of ``[sim]``).  Without it there is one pass.
* ``[fixed]`` — ``selector`` ``"none"``, ``"open"`` or ``"below"`` with ``height`` and
  ``axis`` (:mod:`sim.boundary`).
* ``[tile]`` — the tileable material (``crackbake bake --tile``):
  :class:`baker.pipeline.tile.TileSpec` fields (``size`` in world units, ``aspect``
  "1:1" or "2:1", ``resolution``, ``triangles``, ``gap_width``).
* ``[bake]`` — :class:`baker.pipeline.settings.BakeSettings` fields; ``[colors]`` —
  :class:`baker.package.material.MaterialColors` fields.
* ``[tiers.<name>]`` — quality tiers: ``description``, and ``asset``, ``sim`` and ``bake``
  tables of values that replace the preset's when ``quality = "<name>"`` (a top-level key, or
  ``--quality``, or the override ``quality=<name>``) selects the tier.  The built-in
  presets have ``draft`` (fast previews) and ``paper`` (the triangle count of the paper's
  figure).  Precedence: the preset, then its tier, then ``--set`` overrides.

``None`` (optional settings such as ``bake.output_faces``) is written ``"none"``.
Every error is a :class:`~.preset_schema.PresetError` naming the file, the dotted key and
what is allowed.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from importlib.resources import files
from pathlib import Path
from typing import Any

from .preset_schema import TOP_KEYS, Preset, PresetError, describe, validate

__all__ = ["Preset", "PresetError", "apply_overrides", "builtin_dir", "list_presets",
           "load_preset", "loads_preset", "resolve_dict", "to_toml"]


# --------------------------------------------------------------------------- loading

def builtin_dir() -> Path:
    """The folder of the built-in presets: the ``presets`` package's data (beside the
    source tree in a checkout, in site-packages when installed)."""
    return Path(str(files("presets")))


def _display(path: Path) -> str:
    """How messages name a preset file: ``presets/<name>.toml`` for a built-in one."""
    try:
        return "presets/" + path.resolve().relative_to(builtin_dir().resolve()).as_posix()
    except ValueError:
        return str(path)


def _locate(name_or_path: str | Path, base: Path | None = None) -> Path:
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml" or p.exists() or "/" in s:
        if base is not None and not p.is_absolute() and (base / p).exists():
            return base / p
        return p
    return builtin_dir() / f"{s}.toml"


def _read(path: Path, shown: str) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        avail = ", ".join(n for n, _ in list_presets())
        raise PresetError(shown, "", f"no such preset file (built-in presets: {avail})") from None
    except OSError as exc:
        raise PresetError(shown, "", f"cannot read: {exc}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(shown, "", f"invalid TOML: {exc}") from None


def _merge(parent: dict, child: dict) -> dict:
    out = dict(parent)
    for k, v in child.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _load_raw(path: Path, chain: tuple[Path, ...] = ()) -> tuple[dict, str]:
    """The merged (extends resolved) raw table of ``path`` and its display name; parents
    are validated on their own first so that their errors name their own file."""
    shown = _display(path)
    key = path.resolve()
    if key in chain:
        cycle = " -> ".join(_display(p) for p in chain + (key,))
        raise PresetError(shown, "extends", f"extends cycle: {cycle}")
    d = _read(path, shown)
    ext = d.pop("extends", None)
    if ext is None:
        return d, shown
    if not isinstance(ext, str) or not ext:
        raise PresetError(shown, "extends", f"expected a preset name or path, got {describe(ext)}")
    parent_path = _locate(ext, path.parent)
    if not parent_path.exists():
        avail = ", ".join(n for n, _ in list_presets())
        raise PresetError(shown, "extends", f"no preset {ext!r} (built-in presets: {avail})")
    parent, pshown = _load_raw(parent_path, chain + (key,))
    validate(pshown, parent)
    parent = {k: v for k, v in parent.items() if k != "name"}
    return _merge(parent, d), shown


def _with_tier(d: dict, quality) -> dict:
    """``d`` with the asset, sim and bake values of its tier ``quality`` merged in (unchanged for
    the default quality or an unknown tier: :func:`validate` names the error)."""
    tier = d.get("tiers", {}).get(quality) if isinstance(d.get("tiers"), dict) else None
    if not isinstance(tier, dict):
        return d
    return _merge(d, {k: v for k, v in tier.items() if k in ("asset", "sim", "bake")})


def load_preset(name_or_path: str | Path) -> Preset:
    """Load and validate a preset: a built-in name (``presets/<name>.toml``, shipped with
    the package) or a user file (a ``.toml`` suffix or an existing path)."""
    path = _locate(name_or_path)
    d, shown = _load_raw(path)
    return validate(shown, _with_tier(d, d.get("quality")), str(path))


def loads_preset(text: str, file: str = "<string>") -> Preset:
    """Validate a preset from TOML text (``extends`` is resolved like a built-in name)."""
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(file, "", f"invalid TOML: {exc}") from None
    ext = d.pop("extends", None)
    if ext is not None:
        parent, pshown = _load_raw(_locate(ext))
        validate(pshown, parent)
        d = _merge({k: v for k, v in parent.items() if k != "name"}, d)
    return validate(file, _with_tier(d, d.get("quality")))


def list_presets() -> list[tuple[str, str]]:
    """Built-in presets: (name, one-line description), sorted by name."""
    out = []
    for p in sorted(builtin_dir().glob("*.toml")):
        try:
            desc = load_preset(p).description
        except PresetError as exc:
            desc = f"(invalid: {exc})"
        out.append((p.stem, desc.strip().splitlines()[0] if desc.strip() else ""))
    return out


# --------------------------------------------------------------------------- overrides

def _parse_value(text: str):
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text  # a bare word, e.g. fixed.selector=below


def _apply(d: dict, overrides: list[str], shown: str) -> dict:
    """``d`` with every ``key=value`` override applied in place (and returned)."""
    for item in overrides:
        where = f"{shown} (override {item!r})"
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise PresetError(where, key, "expected key=value with a dotted key, "
                              "e.g. sim.alpha=0.5")
        parts = key.split(".")
        node: Any = d
        for i, part in enumerate(parts[:-1]):
            so_far = ".".join(parts[:i + 1])
            if isinstance(node, list):
                if not part.isdigit() or int(part) >= len(node):
                    raise PresetError(where, key, f"{so_far}: expected an index in "
                                      f"[0, {len(node)})")
                node = node[int(part)]
            elif isinstance(node, dict):
                if part not in node:
                    if part not in TOP_KEYS and i == 0:
                        raise PresetError(where, key, f"unknown key {part!r}; allowed: "
                                          f"{', '.join(TOP_KEYS)}")
                    node[part] = {}
                node = node[part]
            else:
                raise PresetError(where, key, f"{so_far} is not a table")
        last = parts[-1]
        if isinstance(node, list):
            if not last.isdigit() or int(last) >= len(node):
                raise PresetError(where, key, f"expected an index in [0, {len(node)})")
            node[int(last)] = _parse_value(value.strip())
        elif isinstance(node, dict):
            node[last] = _parse_value(value.strip())
        else:
            raise PresetError(where, key, f"{'.'.join(parts[:-1])} is not a table")
    return d


def apply_overrides(name_or_path: str | Path | Preset, overrides: list[str]) -> Preset:
    """Load a preset and apply ``key=value`` overrides (dotted keys, TOML values; an
    integer segment indexes an array: ``fields.0.initial=0.8``)."""
    if isinstance(name_or_path, Preset):
        d, shown = resolve_dict(name_or_path), name_or_path.source or name_or_path.name
        source = name_or_path.source
    else:
        path = _locate(name_or_path)
        d, shown = _load_raw(path)
        source = str(path)
    # the preset, then its tier (chosen by the file or an override), then the overrides
    quality = _apply(copy.deepcopy(d), overrides, shown).get("quality")
    d = _apply(_with_tier(d, quality), overrides, shown)
    shown_over = f"{shown} (with overrides)" if overrides else shown
    return validate(shown_over, d, source)


# --------------------------------------------------------------------------- writing

def _plain(v):
    if v is None:
        return "none"
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def resolve_dict(preset: Preset) -> dict:
    """The preset as a plain dict, every default filled in (``extends`` resolved)."""
    def dc(obj):
        return {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}

    d: dict[str, Any] = {"name": preset.name, "description": preset.description,
                         "scale": preset.scale, "asset": dc(preset.asset), "sim": dc(preset.sim),
                         "fixed": dc(preset.fixed), "bake": dc(preset.bake),
                         "tile": dc(preset.tile), "colors": dc(preset.colors)}
    d["passes"] = [{"reset_stress": p.reset_stress, "sim": {k: _plain(v) for k, v in p.sim}}
                   for p in preset.pass_specs]
    d["fields"] = [{"type": f.type, "pass": f.pass_index, **{k: _plain(v) for k, v in f.params}}
                   for f in preset.fields]
    if preset.tiers:  # kept so that a tier can still be chosen (the values are merged)
        d["tiers"] = copy.deepcopy(preset.tiers)
    return d


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        if not v:
            return "{}"
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(f"cannot write {v!r} as TOML")  # pragma: no cover


def to_toml(preset: Preset) -> str:
    """The fully resolved preset as TOML text (``load_preset`` on it gives an equal
    Preset)."""
    d = resolve_dict(preset)
    lines = [f"{k} = {_toml_value(d[k])}" for k in ("name", "description", "scale")]
    for sec in ("asset", "sim", "fixed", "bake", "tile", "colors"):
        lines += ["", f"[{sec}]"] + [f"{k} = {_toml_value(v)}" for k, v in d[sec].items()]
    for arr in ("passes", "fields"):
        for t in d[arr]:
            lines += ["", f"[[{arr}]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    for name, t in d.get("tiers", {}).items():
        lines += ["", f"[tiers.{name}]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"
