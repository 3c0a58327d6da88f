"""Material presets: TOML files that name an asset, simulation passes, stress fields, a
fixed boundary, bake settings and material colours.

    preset = load_preset("mud")                        # presets/mud.toml
    preset = load_preset("my.toml")                    # a user file
    preset = apply_overrides("mud", ["sim.alpha=0.5", "bake.resolution=512"])
    bake(build_asset(preset), "out/", passes=preset.passes(),
         settings=preset.bake_settings(), fixed_selector=preset.fixed_selector())

File layout (every table optional except where noted; defaults are the dataclasses'):

* ``name``, ``description``, ``scale`` — strings; ``extends = "mud"`` (a built-in name or
  a path relative to the file) merges the parent's tables recursively, the child wins
  (arrays such as ``[[fields]]`` are replaced as a whole).
* ``[asset]`` — procedural default asset (:class:`AssetSpec`, :func:`build_asset`).
* ``[sim]`` — :class:`sim.SimParams` fields.
* ``[[fields]]`` — ``type`` (see :data:`FIELD_TYPES`), that field's parameters, and an
  optional ``pass`` (index into the passes, default 0).
* ``[[passes]]`` — per pass: ``reset_stress`` (bool) and ``sim`` (an inline table of
  SimParams overrides on top of ``[sim]``).  Without it there is one pass.
* ``[fixed]`` — ``selector`` ``"none"``, ``"open"`` or ``"below"`` with ``height`` and
  ``axis`` (:mod:`sim.boundary`).
* ``[bake]`` — :class:`baker.bake.BakeSettings` fields; ``[colors]`` —
  :class:`baker.package.MaterialColors` fields.

``None`` (optional settings such as ``bake.output_faces``) is written ``"none"``.
Every error is a :class:`PresetError` naming the file, the dotted key and what is
allowed.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sim import SimParams
from sim.boundary import BelowHeight, fixed_mask
from sim.fields import (
    CurvatureBias,
    CurvatureScale,
    Directional,
    Impact,
    Rings,
    StressField,
    UniformShrinkage,
)

from .package import MaterialColors
from .pipeline.bake import BakeSettings
from .pipeline.fields import ImageStress

PRESET_DIR = Path(__file__).resolve().parents[1] / "presets"
REPO_ROOT = PRESET_DIR.parent

ASSET_KINDS = ("plane", "cylinder", "cup", "sphere", "bump", "log")
FIELD_TYPES = ("uniform", "directional", "across_grain", "rings", "impact", "image",
               "curvature_bias", "curvature_scale")
SELECTORS = ("none", "open", "below")


class PresetError(ValueError):
    """A preset file (or override) is invalid: ``<file>: <dotted key>: <what is allowed>``."""

    def __init__(self, file: str, key: str, message: str):
        self.file, self.key = file, key
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


# --------------------------------------------------------------------------- schema

@dataclass(frozen=True)
class AssetSpec:
    """The procedural default asset (mesh units; the paper's figures use unit sizes).

    kind : "plane" (square in z = 0), "bump" (plane with a Gaussian bump), "log" (a disk
        cut from a plane: a sawn log end), "cylinder"/"cup" (open tube around z from 0 to
        ``height``), "sphere" (icosphere).
    size : side of the plane/bump/log square.  cells : grid cells per side.
    radius : cylinder/sphere radius, log disk radius.  height : cylinder height.
    around, up : cylinder cells.  subdivisions : icosphere subdivisions.
    bump_height, bump_width : Gaussian bump amplitude and σ (mesh units).
    jitter : vertex jitter of plane and cylinder grids (× cell size).
    """

    kind: str = "plane"
    size: float = 1.0
    cells: int = 40
    radius: float = 0.5
    height: float = 1.0
    around: int = 48
    up: int = 32
    subdivisions: int = 4
    bump_height: float = 0.25
    bump_width: float = 0.15
    jitter: float = 0.25

    def __post_init__(self):
        def need(ok, name, what):
            if not ok:
                raise ValueError(f"AssetSpec.{name}: expected {what}, got {getattr(self, name)!r}")

        need(self.kind in ASSET_KINDS, "kind", f"one of {list(ASSET_KINDS)}")
        for k in ("size", "radius", "height", "bump_width"):
            need(math.isfinite(getattr(self, k)) and getattr(self, k) > 0, k, "a finite value > 0")
        need(math.isfinite(self.bump_height), "bump_height", "a finite value")
        need(1 <= self.cells <= 1000, "cells", "an integer in [1, 1000]")
        need(3 <= self.around <= 2000, "around", "an integer in [3, 2000]")
        need(1 <= self.up <= 2000, "up", "an integer in [1, 2000]")
        need(0 <= self.subdivisions <= 7, "subdivisions", "an integer in [0, 7]")
        need(0 <= self.jitter < 0.5, "jitter", "a value in [0, 0.5)")


@dataclass(frozen=True)
class FixedSpec:
    """Fixed boundary: ``selector`` "none", "open" (every open-boundary vertex) or "below"
    (open-boundary vertices with ``position[axis] ≤ height``)."""

    selector: str = "none"
    height: float = 0.0
    axis: int = 2

    def __post_init__(self):
        if self.selector not in SELECTORS:
            raise ValueError(f"FixedSpec.selector: expected one of {list(SELECTORS)}, "
                             f"got {self.selector!r}")
        BelowHeight(self.height, self.axis)  # validates height and axis


@dataclass(frozen=True)
class FieldSpec:
    """One stress field: its ``type``, its parameters (sorted (key, value) pairs, vectors
    as tuples, every parameter filled in) and the pass it belongs to."""

    type: str
    params: tuple[tuple[str, Any], ...]
    pass_index: int = 0

    def build(self, base: Path | None = None) -> StressField:
        """The field; an image path is taken relative to ``base`` (the preset's folder)."""
        kw = dict(self.params)
        if self.type == "across_grain":
            return Directional.across_grain(**kw)
        if self.type == "image" and base is not None and not Path(kw["image"]).is_absolute():
            kw["image"] = str(base / kw["image"])
        return _FIELD_CLASSES[self.type](**kw)


@dataclass(frozen=True)
class PassSpec:
    """One simulation pass: SimParams overrides (sorted pairs) on top of ``[sim]``."""

    sim: tuple[tuple[str, Any], ...] = ()
    reset_stress: bool = False


@dataclass(frozen=True)
class Preset:
    """A fully validated preset (see the module docstring)."""

    name: str
    description: str
    scale: str
    asset: AssetSpec
    sim: SimParams
    fields: tuple[FieldSpec, ...]
    passes_: tuple[PassSpec, ...]
    fixed: FixedSpec
    bake: BakeSettings
    colors_: MaterialColors
    source: str = field(default="", compare=False)

    def passes(self) -> list[tuple[SimParams, list[StressField], bool]]:
        """[(SimParams, fields, reset_stress)] per pass, for ``baker.bake.bake(passes=...)``."""
        base = Path(self.source).parent if self.source else None
        return [(dataclasses.replace(self.sim, **dict(p.sim)),
                 [f.build(base) for f in self.fields if f.pass_index == i], p.reset_stress)
                for i, p in enumerate(self.passes_)]

    def reset_stress(self) -> list[bool]:
        """Per pass: reset the stress before it (``Simulation.run(reset_stress=...)``)."""
        return [p.reset_stress for p in self.passes_]

    def fixed_selector(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
        """A ``(positions, faces) -> (N,) bool`` fixed mask, or None for no fixed boundary."""
        if self.fixed.selector == "none":
            return None
        sel = "open" if self.fixed.selector == "open" else BelowHeight(self.fixed.height,
                                                                       self.fixed.axis)
        return lambda positions, faces: fixed_mask(positions, faces, sel)

    def bake_settings(self) -> BakeSettings:
        return self.bake

    def colors(self) -> MaterialColors:
        return self.colors_


_FIELD_CLASSES: dict[str, type] = {
    "uniform": UniformShrinkage, "directional": Directional, "rings": Rings,
    "impact": Impact, "curvature_bias": CurvatureBias, "curvature_scale": CurvatureScale,
    "image": ImageStress,
}
# across_grain is a constructor, not a class: its parameters (name -> (annotation, default))
_ACROSS_GRAIN = {"grain": ("tuple[float, float, float]", dataclasses.MISSING),
                 "normal": ("tuple[float, float, float]", (0.0, 0.0, 1.0)),
                 "magnitude": ("float", 1.0), "rate": ("float", 0.0)}


def _across_grain(**kw) -> Directional:
    defaults = {k: d for k, (_, d) in _ACROSS_GRAIN.items() if d is not dataclasses.MISSING}
    return Directional.across_grain(**{**defaults, **kw})


_TOP_KEYS = ("name", "description", "scale", "extends", "asset", "sim", "fields", "passes",
             "fixed", "bake", "colors")


def _params_of(cls_or_type) -> dict[str, tuple[str, Any]]:
    """name -> (annotation string, default or MISSING)."""
    if cls_or_type == "across_grain":
        return dict(_ACROSS_GRAIN)
    return {f.name: (str(f.type), f.default) for f in dataclasses.fields(cls_or_type)}


# --------------------------------------------------------------------------- validation

def _describe(v) -> str:
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array " + json.dumps(v, default=str)
    return repr(v)


def _coerce(file: str, key: str, value, annotation: str):
    """Check a TOML value against a dataclass annotation; return the Python value."""
    optional = annotation.endswith("| None")
    base = annotation.replace("| None", "").strip()
    if optional and isinstance(value, str) and value.lower() == "none":
        return None
    extra = ' or "none"' if optional else ""
    if base == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise PresetError(file, key, f"expected a number{extra}, got {_describe(value)}")
        return float(value)
    if base == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise PresetError(file, key, f"expected an integer{extra}, got {_describe(value)}")
        return value
    if base == "bool":
        if not isinstance(value, bool):
            raise PresetError(file, key, f"expected true or false, got {_describe(value)}")
        return value
    if base == "str":
        if not isinstance(value, str):
            raise PresetError(file, key, f"expected a string, got {_describe(value)}")
        return value
    if base == "tuple[float, float, float]":
        if (not isinstance(value, list) or len(value) != 3
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) for x in value)):
            raise PresetError(file, key, f"expected an array of 3 numbers, got {_describe(value)}")
        return tuple(float(x) for x in value)
    raise PresetError(file, key, f"unsupported parameter type {annotation}")  # pragma: no cover


def _strip_prefix(msg: str) -> str:
    """'SimParams.alpha: expected …' -> 'expected …'."""
    head, sep, rest = msg.partition(": ")
    return rest if sep and " " not in head else msg


def _construct(file: str, section: str, factory, params: dict[str, tuple[str, Any]],
               table, required_ok: bool = False, allow: tuple[str, ...] = ()):
    """Validate ``table`` against ``params`` and call ``factory(**values)``; map every
    problem to a PresetError on ``section.key``."""
    if not isinstance(table, dict):
        raise PresetError(file, section, f"expected a table, got {_describe(table)}")
    values = {}
    for k, v in table.items():
        if k in allow:
            continue
        if k not in params:
            raise PresetError(file, f"{section}.{k}",
                              f"unknown key; allowed: {', '.join(list(params) + list(allow))}")
        values[k] = _coerce(file, f"{section}.{k}", v, params[k][0])
    for k, (_, default) in params.items():
        if default is dataclasses.MISSING and k not in values:
            raise PresetError(file, f"{section}.{k}", "required key is missing")
    try:
        return factory(**values), values
    except (ValueError, TypeError) as exc:
        msg = str(exc)
        attr = msg.partition(":")[0].rpartition(".")[2]
        if attr in values:
            raise PresetError(file, f"{section}.{attr}", _strip_prefix(msg)) from None
        # else blame the first user key that fails on its own (required keys kept)
        required = {k: values[k] for k, (_, d) in params.items() if d is dataclasses.MISSING}
        blamed = next(iter(values), "")
        for k, v in values.items():
            try:
                factory(**{**required, k: v})
            except (ValueError, TypeError):
                blamed = k
                break
        key = f"{section}.{blamed}" if blamed else section
        raise PresetError(file, key, _strip_prefix(str(exc))) from None


def _check_colors(file: str, c: MaterialColors):
    for k in ("surface", "crack"):
        if not all(0.0 <= x <= 1.0 for x in getattr(c, k)):
            raise PresetError(file, f"colors.{k}", "expected 3 sRGB components in [0, 1], "
                              f"got {list(getattr(c, k))}")
    for k in ("roughness_surface", "roughness_crack", "metallic", "crack_darkening"):
        if not 0.0 <= getattr(c, k) <= 1.0:
            raise PresetError(file, f"colors.{k}", f"expected a number in [0, 1], "
                              f"got {getattr(c, k)!r}")


def _validate(file: str, d: dict, source: str = "") -> Preset:
    for k in d:
        if k not in _TOP_KEYS:
            raise PresetError(file, k, f"unknown key; allowed: {', '.join(_TOP_KEYS)}")
    texts = {}
    for k in ("name", "description", "scale"):
        v = d.get(k, "")
        if not isinstance(v, str):
            raise PresetError(file, k, f"expected a string, got {_describe(v)}")
        texts[k] = v
    if not texts["name"]:
        texts["name"] = Path(file).stem
    asset, _ = _construct(file, "asset", AssetSpec, _params_of(AssetSpec), d.get("asset", {}))
    sim, _ = _construct(file, "sim", SimParams, _params_of(SimParams), d.get("sim", {}))
    fixed, _ = _construct(file, "fixed", FixedSpec, _params_of(FixedSpec), d.get("fixed", {}))
    bake, _ = _construct(file, "bake", BakeSettings, _params_of(BakeSettings), d.get("bake", {}))
    colors, _ = _construct(file, "colors", MaterialColors, _params_of(MaterialColors),
                           d.get("colors", {}))
    _check_colors(file, colors)

    raw_passes = d.get("passes", [])
    if not isinstance(raw_passes, list) or not all(isinstance(p, dict) for p in raw_passes):
        raise PresetError(file, "passes", "expected an array of tables ([[passes]])")
    passes = []
    sim_params = _params_of(SimParams)
    for i, p in enumerate(raw_passes):
        for k in p:
            if k not in ("sim", "reset_stress"):
                raise PresetError(file, f"passes[{i}].{k}", "unknown key; allowed: sim, reset_stress")
        reset = _coerce(file, f"passes[{i}].reset_stress", p.get("reset_stress", False), "bool")
        over = p.get("sim", {})
        # validate the overrides on top of [sim]
        _, vals = _construct(file, f"passes[{i}].sim",
                             lambda **kw: dataclasses.replace(sim, **kw), sim_params, over)
        passes.append(PassSpec(tuple(sorted(vals.items())), reset))
    if not passes:
        passes = [PassSpec()]

    raw_fields = d.get("fields", [])
    if not isinstance(raw_fields, list) or not all(isinstance(f, dict) for f in raw_fields):
        raise PresetError(file, "fields", "expected an array of tables ([[fields]])")
    fields = []
    for i, f in enumerate(raw_fields):
        sec = f"fields[{i}]"
        t = f.get("type")
        if t not in FIELD_TYPES:
            raise PresetError(file, f"{sec}.type", f"expected one of {list(FIELD_TYPES)}, "
                              f"got {_describe(t) if t is not None else 'nothing'}")
        pidx = f.get("pass", 0)
        if isinstance(pidx, bool) or not isinstance(pidx, int) or not 0 <= pidx < len(passes):
            raise PresetError(file, f"{sec}.pass", f"expected a pass index in [0, {len(passes)}) "
                              f"(one per [[passes]] table), got {_describe(pidx)}")
        params = _params_of(t if t == "across_grain" else _FIELD_CLASSES[t])
        factory = _across_grain if t == "across_grain" else _FIELD_CLASSES[t]
        _, vals = _construct(file, sec, factory, params, f, allow=("type", "pass"))
        full = {k: vals.get(k, dflt) for k, (_, dflt) in params.items()}
        fields.append(FieldSpec(t, tuple(sorted(full.items())), pidx))

    return Preset(texts["name"], texts["description"], texts["scale"], asset, sim,
                  tuple(fields), tuple(passes), fixed, bake, colors, source)


# --------------------------------------------------------------------------- loading

def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def _locate(name_or_path: str | Path, base: Path | None = None) -> Path:
    s = str(name_or_path)
    p = Path(s)
    if p.suffix == ".toml" or p.exists() or "/" in s:
        if base is not None and not p.is_absolute() and (base / p).exists():
            return base / p
        return p
    return PRESET_DIR / f"{s}.toml"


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
        raise PresetError(shown, "extends", f"expected a preset name or path, got {_describe(ext)}")
    parent_path = _locate(ext, path.parent)
    if not parent_path.exists():
        avail = ", ".join(n for n, _ in list_presets())
        raise PresetError(shown, "extends", f"no preset {ext!r} (built-in presets: {avail})")
    parent, pshown = _load_raw(parent_path, chain + (key,))
    _validate(pshown, parent)
    parent = {k: v for k, v in parent.items() if k != "name"}
    return _merge(parent, d), shown


def load_preset(name_or_path: str | Path) -> Preset:
    """Load and validate a preset: a built-in name (``presets/<name>.toml`` next to the
    baker package) or a user file (a ``.toml`` suffix or an existing path)."""
    path = _locate(name_or_path)
    d, shown = _load_raw(path)
    return _validate(shown, d, str(path))


def loads_preset(text: str, file: str = "<string>") -> Preset:
    """Validate a preset from TOML text (``extends`` is resolved like a built-in name)."""
    try:
        d = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(file, "", f"invalid TOML: {exc}") from None
    ext = d.pop("extends", None)
    if ext is not None:
        parent, pshown = _load_raw(_locate(ext))
        _validate(pshown, parent)
        d = _merge({k: v for k, v in parent.items() if k != "name"}, d)
    return _validate(file, d)


def list_presets() -> list[tuple[str, str]]:
    """Built-in presets: (name, one-line description), sorted by name."""
    out = []
    for p in sorted(PRESET_DIR.glob("*.toml")):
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
                    if part not in _TOP_KEYS and i == 0:
                        raise PresetError(where, key, f"unknown key {part!r}; allowed: "
                                          f"{', '.join(_TOP_KEYS)}")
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
    shown_over = f"{shown} (with overrides)" if overrides else shown
    return _validate(shown_over, d, source)


# --------------------------------------------------------------------------- writing

def _plain(v):
    if v is None:
        return "none"
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    return v


def resolve_dict(preset: Preset) -> dict:
    """The preset as a plain dict, every default filled in (``extends`` resolved)."""
    dc = lambda obj: {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    d: dict[str, Any] = {"name": preset.name, "description": preset.description,
                         "scale": preset.scale, "asset": dc(preset.asset), "sim": dc(preset.sim),
                         "fixed": dc(preset.fixed), "bake": dc(preset.bake),
                         "colors": dc(preset.colors_)}
    d["passes"] = [{"reset_stress": p.reset_stress, "sim": {k: _plain(v) for k, v in p.sim}}
                   for p in preset.passes_]
    d["fields"] = [{"type": f.type, "pass": f.pass_index, **{k: _plain(v) for k, v in f.params}}
                   for f in preset.fields]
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
        return "{ " + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + " }" if v else "{}"
    raise TypeError(f"cannot write {v!r} as TOML")  # pragma: no cover


def to_toml(preset: Preset) -> str:
    """The fully resolved preset as TOML text (``load_preset`` on it gives an equal
    Preset)."""
    d = resolve_dict(preset)
    lines = [f"{k} = {_toml_value(d[k])}" for k in ("name", "description", "scale")]
    for sec in ("asset", "sim", "fixed", "bake", "colors"):
        lines += ["", f"[{sec}]"] + [f"{k} = {_toml_value(v)}" for k, v in d[sec].items()]
    for arr in ("passes", "fields"):
        for t in d[arr]:
            lines += ["", f"[[{arr}]]"] + [f"{k} = {_toml_value(v)}" for k, v in t.items()]
    return "\n".join(lines) + "\n"


# --------------------------------------------------------------------------- assets

def build_asset(preset: Preset):
    """The preset's procedural default asset as a :class:`baker.load.LoadedMesh`."""
    from sim import primitives

    from .pipeline.load import load_mesh_arrays

    a = preset.asset
    if a.kind in ("plane", "bump", "log"):
        pos, faces = primitives.plane(a.cells, a.size, a.jitter, rng=0)
        if a.kind == "bump":
            r2 = (pos[:, 0] ** 2 + pos[:, 1] ** 2) / (2 * a.bump_width ** 2)
            pos[:, 2] = a.bump_height * np.exp(-r2)
        elif a.kind == "log":
            c = pos[faces].mean(axis=1)
            r = min(a.radius, 0.5 * a.size)
            keep = np.hypot(c[:, 0], c[:, 1]) <= r
            used, faces = np.unique(faces[keep], return_inverse=True)
            pos, faces = pos[used], faces.reshape(-1, 3)
    elif a.kind in ("cylinder", "cup"):
        pos, faces = primitives.cylinder(a.around, a.up, a.radius, a.height, a.jitter, rng=0)
    else:  # sphere
        pos, faces = primitives.icosphere(a.subdivisions, a.radius)
    return load_mesh_arrays(pos, faces, name=preset.name.replace(" ", "_") or a.kind)
