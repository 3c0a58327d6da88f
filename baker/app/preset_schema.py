"""The preset schema: the validated :class:`Preset` and the checks that turn a TOML table
into it.

Each table maps onto a frozen dataclass — ``[asset]`` :class:`~.builtin_assets.AssetSpec`,
``[sim]`` :class:`sim.SimParams`, ``[fixed]`` :class:`FixedSpec`, ``[bake]``
:class:`~baker.pipeline.settings.BakeSettings`, ``[tile]``
:class:`~baker.pipeline.tile.TileSpec` (a tileable material's size, aspect, resolution,
triangles and gap width), ``[colors]``
:class:`~baker.package.material.MaterialColors`, each ``[[fields]]`` entry one of
:data:`FIELD_TYPES`, each ``[[passes]]`` entry a :class:`PassSpec`.  Values are coerced by
the dataclass fields' resolved types (``typing.get_type_hints``: float, int, bool, str,
``X | None`` written ``"none"``, fixed-length float tuples); the dataclass then checks
ranges itself, and a failure is blamed on the key whose own value causes it (the first
whose default — or, for a required key, a valid stand-in — makes the construction work),
so every :class:`PresetError` names the file, the dotted key and what is allowed without
reading the key from the exception's text.

A new stress field for presets: one entry in :data:`FIELD_TYPES` (a field class of
``sim.fields`` or :mod:`baker.pipeline.fields`, or a constructor with its
:class:`Param` s).
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from baker.package.material import MaterialColors
from baker.pipeline.fields import ImageStress
from baker.pipeline.settings import BakeSettings, Pass
from baker.pipeline.tile import TileSpec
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

from .builtin_assets import AssetSpec

SELECTORS = ("none", "open", "below")
TOP_KEYS = ("name", "description", "scale", "extends", "asset", "sim", "fields", "passes",
            "fixed", "bake", "tile", "colors", "tiers", "quality")
TIER_KEYS = ("description", "asset", "sim", "bake")
DEFAULT_QUALITY = "default"  #: the preset's own values, no tier
Vec3 = tuple[float, float, float]


class PresetError(ValueError):
    """A preset file (or override) is invalid: ``<file>: <dotted key>: <what is allowed>``."""

    def __init__(self, file: str, key: str, message: str):
        self.file, self.key = file, key
        super().__init__(f"{file}: {key}: {message}" if key else f"{file}: {message}")


class Param(NamedTuple):
    """One settable parameter: its type and default (``dataclasses.MISSING``: required)."""

    type: Any
    default: Any = dataclasses.MISSING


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


def params_of(cls) -> dict[str, Param]:
    """The parameters of a frozen dataclass: resolved field types and defaults."""
    hints = typing.get_type_hints(cls)
    return {f.name: Param(hints[f.name], f.default) for f in dataclasses.fields(cls)}


def _across_grain(grain, normal=(0.0, 0.0, 1.0), magnitude=1.0, rate=0.0) -> Directional:
    return Directional.across_grain(grain, normal, magnitude, rate)


#: ``type`` of a ``[[fields]]`` entry → (constructor, its parameters).
FIELD_TYPES: dict[str, tuple[Callable[..., StressField], dict[str, Param]]] = {
    "uniform": (UniformShrinkage, params_of(UniformShrinkage)),
    "directional": (Directional, params_of(Directional)),
    "across_grain": (_across_grain, {"grain": Param(Vec3), "normal": Param(Vec3, (0.0, 0.0, 1.0)),
                                     "magnitude": Param(float, 1.0), "rate": Param(float, 0.0)}),
    "rings": (Rings, params_of(Rings)),
    "impact": (Impact, params_of(Impact)),
    "image": (ImageStress, params_of(ImageStress)),
    "curvature_bias": (CurvatureBias, params_of(CurvatureBias)),
    "curvature_scale": (CurvatureScale, params_of(CurvatureScale)),
}


#: Why a field of this type does not tile (its stress is not periodic on a flat torus);
#: a field type not named here is periodic (uniform, directional, across_grain) or, for
#: images, periodic when its image repeats without a seam (:meth:`FieldSpec.tile_refusal`).
NOT_PERIODIC = {
    "impact": "its impact field radiates from one point, so it is not periodic",
    "rings": "its rings are centred on one point, so they are not periodic",
    "curvature_bias": "its field follows the surface's curvature, and a tile is flat",
    "curvature_scale": "its field follows the surface's curvature, and a tile is flat",
}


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
        if self.type == "image" and base is not None and not Path(kw["image"]).is_absolute():
            kw["image"] = str(base / kw["image"])
        return FIELD_TYPES[self.type][0](**kw)

    def tile_refusal(self, base: Path | None = None) -> str | None:
        """Why this field cannot make a tileable material, or None when it can."""
        if self.type in NOT_PERIODIC:
            return NOT_PERIODIC[self.type]
        if self.type == "image":
            f = self.build(base)
            if not f.tiles():
                return (f"its image {Path(f.image).name} does not repeat without a seam "
                        f"(its opposite edges differ)")
        return None


@dataclass(frozen=True)
class PassSpec:
    """One simulation pass: SimParams overrides (sorted pairs) on top of ``[sim]``."""

    sim: tuple[tuple[str, Any], ...] = ()
    reset_stress: bool = False


@dataclass(frozen=True)
class Preset:
    """A fully validated preset (see the module docstring); ``source`` is its file."""

    name: str
    description: str
    scale: str
    asset: AssetSpec
    sim: SimParams
    fields: tuple[FieldSpec, ...]
    pass_specs: tuple[PassSpec, ...]
    fixed: FixedSpec
    bake: BakeSettings
    colors: MaterialColors
    source: str = field(default="", compare=False)
    #: the quality tier the values come from ("default": the preset's own) and the tiers
    #: it offers (name → its raw description/asset/sim/bake table): the tier's values are
    #: already in ``asset``, ``sim`` and ``bake``; these say where they came from
    quality: str = field(default=DEFAULT_QUALITY, compare=False)
    tiers: dict = field(default_factory=dict, compare=False)
    tile: TileSpec = TileSpec()

    def passes(self) -> list[Pass]:
        """The simulation passes, for :func:`baker.pipeline.bake.bake`."""
        base = Path(self.source).parent if self.source else None
        return [Pass(dataclasses.replace(self.sim, **dict(p.sim)),
                     tuple(f.build(base) for f in self.fields if f.pass_index == i),
                     p.reset_stress)
                for i, p in enumerate(self.pass_specs)]

    def fixed_selector(self) -> Callable[[np.ndarray, np.ndarray], np.ndarray] | None:
        """A ``(positions, faces) -> (N,) bool`` fixed mask, or None for no fixed boundary."""
        if self.fixed.selector == "none":
            return None
        sel = "open" if self.fixed.selector == "open" else BelowHeight(self.fixed.height,
                                                                       self.fixed.axis)
        return lambda positions, faces: fixed_mask(positions, faces, sel)

    def tile_refusal(self) -> str | None:
        """Why this preset cannot bake a tileable material (one line, naming the field),
        or None when every field is periodic."""
        base = Path(self.source).parent if self.source else None
        for i, f in enumerate(self.fields):
            why = f.tile_refusal(base)
            if why:
                return f"preset {self.name!r} does not tile: fields[{i}] ({f.type}): {why}"
        return None

    @property
    def asset_name(self) -> str:
        """The built-in asset's name: the preset's name (spaces → ``_``), else its kind."""
        return self.name.replace(" ", "_") or self.asset.kind


# --------------------------------------------------------------------------- coercion

def describe(v) -> str:
    """A TOML value as a user would write it (for messages)."""
    if isinstance(v, str):
        return repr(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, dict):
        return "a table"
    if isinstance(v, list):
        return "an array " + json.dumps(v, default=str)
    return repr(v)


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


_WHAT = {float: "a number", int: "an integer", bool: "true or false", str: "a string"}


def _convert(value, tp) -> tuple[bool, Any]:
    """(True, ``value`` as ``tp``) or (False, None) when it is not one."""
    if typing.get_origin(tp) is tuple:
        n = len(typing.get_args(tp))
        ok = isinstance(value, list) and len(value) == n and all(_number(x) for x in value)
        return ok, tuple(float(x) for x in value) if ok else None
    if tp is float:
        return _number(value), float(value) if _number(value) else None
    if tp is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        return ok, value if ok else None
    if tp in (bool, str):
        return isinstance(value, tp), value
    raise TypeError(f"unsupported parameter type {tp!r}")  # pragma: no cover - schema bug


def _expected(tp) -> str:
    if typing.get_origin(tp) is tuple:
        return f"an array of {len(typing.get_args(tp))} numbers"
    return _WHAT[tp]


def coerce(file: str, key: str, value, tp):
    """``value`` (from TOML) as Python type ``tp`` (``X | None`` takes ``"none"``), or a
    PresetError naming ``key`` and what is expected."""
    args = typing.get_args(tp)
    optional = isinstance(tp, types.UnionType) and type(None) in args
    if optional:
        if isinstance(value, str) and value.lower() == "none":
            return None
        (tp,) = [a for a in args if a is not type(None)]
    ok, out = _convert(value, tp)
    if not ok:
        alt = ' or "none"' if optional else ""
        raise PresetError(file, key, f"expected {_expected(tp)}{alt}, got {describe(value)}")
    return out


def _reason(exc: Exception) -> str:
    """The dataclass's message without its ``Class.field: `` qualifier (the key names it)."""
    text = str(exc)
    head, sep, rest = text.partition(": ")
    return rest if sep and " " not in head else text


def construct(file: str, section: str, factory: Callable, params: dict[str, Param], table,
              allow: tuple[str, ...] = ()):
    """Check ``table`` against ``params`` and call ``factory(**values)``; returns
    (object, values).  Every problem is a PresetError on ``section.<key>``: the field a
    :class:`~baker.pipeline.params.FieldError` names, else the key to blame found by
    :func:`_blame` — never read from the exception's text."""
    if not isinstance(table, dict):
        raise PresetError(file, section, f"expected a table, got {describe(table)}")
    values = {}
    for k, v in table.items():
        if k in allow:
            continue
        if k not in params:
            raise PresetError(file, f"{section}.{k}",
                              f"unknown key; allowed: {', '.join(list(params) + list(allow))}")
        values[k] = coerce(file, f"{section}.{k}", v, params[k].type)
    missing = [k for k, p in params.items() if p.default is dataclasses.MISSING and k not in values]
    if missing:
        raise PresetError(file, f"{section}.{missing[0]}", "required key is missing")
    try:
        return factory(**values), values
    except (ValueError, TypeError) as exc:
        key = getattr(exc, "field", None)  # a cross-field check that names its field
        key = key if key in params else _blame(factory, params, values)
        raise PresetError(file, f"{section}.{key}" if key else section, _reason(exc)) from None


#: Stand-in values tried for a required parameter when looking for the key to blame.
_PROBES = {float: (1.0, 0.5), int: (1,), bool: (False,), str: (),
           Vec3: ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0))}


def _works(factory, kw) -> bool:
    try:
        factory(**kw)
    except (ValueError, TypeError):
        return False
    return True


def _blame(factory, params: dict[str, Param], values: dict) -> str | None:
    """The key whose own value makes ``factory(**values)`` fail: the first optional key
    whose default instead makes it work, else the first required key that some valid
    stand-in value fixes; None when no single key is to blame (the section is)."""
    for k in values:
        if params[k].default is not dataclasses.MISSING and \
                _works(factory, {**values, k: params[k].default}):
            return k
    for k in values:
        if params[k].default is dataclasses.MISSING and any(
                _works(factory, {**values, k: probe}) for probe in _PROBES.get(params[k].type, ())):
            return k
    return None


def _check_colors(file: str, c: MaterialColors) -> None:
    for k in ("surface", "crack"):
        if not all(0.0 <= x <= 1.0 for x in getattr(c, k)):
            raise PresetError(file, f"colors.{k}", "expected 3 sRGB components in [0, 1], "
                              f"got {list(getattr(c, k))}")
    for k in ("roughness_surface", "roughness_crack", "metallic", "crack_darkening"):
        if not 0.0 <= getattr(c, k) <= 1.0:
            raise PresetError(file, f"colors.{k}", f"expected a number in [0, 1], "
                              f"got {getattr(c, k)!r}")


def _table_array(file: str, key: str, raw) -> list[dict]:
    if not isinstance(raw, list) or not all(isinstance(p, dict) for p in raw):
        raise PresetError(file, key, f"expected an array of tables ([[{key}]])")
    return raw


def validate(file: str, d: dict, source: str = "") -> Preset:
    """A :class:`Preset` from a merged (``extends`` resolved) TOML table; ``file`` is how
    messages name it, ``source`` its path."""
    for k in d:
        if k not in TOP_KEYS:
            raise PresetError(file, k, f"unknown key; allowed: {', '.join(TOP_KEYS)}")
    texts = {k: coerce(file, k, d.get(k, ""), str) for k in ("name", "description", "scale")}
    texts["name"] = texts["name"] or Path(file).stem
    asset, _ = construct(file, "asset", AssetSpec, params_of(AssetSpec), d.get("asset", {}))
    sim, _ = construct(file, "sim", SimParams, params_of(SimParams), d.get("sim", {}))
    fixed, _ = construct(file, "fixed", FixedSpec, params_of(FixedSpec), d.get("fixed", {}))
    bake, _ = construct(file, "bake", BakeSettings, params_of(BakeSettings), d.get("bake", {}))
    tile, _ = construct(file, "tile", TileSpec, params_of(TileSpec), d.get("tile", {}))
    colors, _ = construct(file, "colors", MaterialColors, params_of(MaterialColors),
                          d.get("colors", {}))
    _check_colors(file, colors)

    passes = []
    for i, p in enumerate(_table_array(file, "passes", d.get("passes", []))):
        for k in p:
            if k not in ("sim", "reset_stress"):
                raise PresetError(file, f"passes[{i}].{k}",
                                  "unknown key; allowed: sim, reset_stress")
        reset = coerce(file, f"passes[{i}].reset_stress", p.get("reset_stress", False), bool)
        # the overrides are checked on top of [sim]
        _, vals = construct(file, f"passes[{i}].sim", lambda **kw: dataclasses.replace(sim, **kw),
                            params_of(SimParams), p.get("sim", {}))
        passes.append(PassSpec(tuple(sorted(vals.items())), reset))
    passes = passes or [PassSpec()]

    fields = []
    for i, f in enumerate(_table_array(file, "fields", d.get("fields", []))):
        sec = f"fields[{i}]"
        t = f.get("type")
        if t not in FIELD_TYPES:
            raise PresetError(file, f"{sec}.type", f"expected one of {list(FIELD_TYPES)}, "
                              f"got {describe(t) if t is not None else 'nothing'}")
        pidx = f.get("pass", 0)
        if isinstance(pidx, bool) or not isinstance(pidx, int) or not 0 <= pidx < len(passes):
            raise PresetError(file, f"{sec}.pass", f"expected a pass index in [0, {len(passes)}) "
                              f"(one per [[passes]] table), got {describe(pidx)}")
        factory, params = FIELD_TYPES[t]
        _, vals = construct(file, sec, factory, params, f, allow=("type", "pass"))
        full = {k: vals.get(k, p.default) for k, p in params.items()}
        fields.append(FieldSpec(t, tuple(sorted(full.items())), pidx))

    tiers = _check_tiers(file, d, asset, sim, bake)
    quality = coerce(file, "quality", d.get("quality", DEFAULT_QUALITY), str)
    if quality != DEFAULT_QUALITY and quality not in tiers:
        names = ", ".join([DEFAULT_QUALITY] + sorted(tiers))
        raise PresetError(file, "quality", f"expected one of {names} (the preset's [tiers]), "
                          f"got {quality!r}")
    return Preset(texts["name"], texts["description"], texts["scale"], asset, sim,
                  tuple(fields), tuple(passes), fixed, bake, colors, source, quality, tiers,
                  tile)


def _check_tiers(file: str, d: dict, asset: AssetSpec, sim: SimParams,
                 bake: BakeSettings) -> dict:
    """The preset's ``[tiers.<name>]`` tables (name → table), each checked: ``description``
    (a string), ``asset``, ``sim`` and ``bake`` (AssetSpec / SimParams / BakeSettings
    values on top of the preset's own)."""
    tiers = d.get("tiers", {})
    if not isinstance(tiers, dict):
        raise PresetError(file, "tiers", f"expected a table of tiers ([tiers.paper] …), "
                          f"got {describe(tiers)}")
    for name, t in tiers.items():
        sec = f"tiers.{name}"
        if name == DEFAULT_QUALITY:
            raise PresetError(file, sec, f"{DEFAULT_QUALITY!r} is the preset's own values, "
                              "not a tier name")
        if not isinstance(t, dict):
            raise PresetError(file, sec, f"expected a table, got {describe(t)}")
        for k in t:
            if k not in TIER_KEYS:
                raise PresetError(file, f"{sec}.{k}", f"unknown key; allowed: {', '.join(TIER_KEYS)}")
        coerce(file, f"{sec}.description", t.get("description", ""), str)
        construct(file, f"{sec}.asset", lambda **kw: dataclasses.replace(asset, **kw),
                  params_of(AssetSpec), t.get("asset", {}))
        construct(file, f"{sec}.sim", lambda **kw: dataclasses.replace(sim, **kw),
                  params_of(SimParams), t.get("sim", {}))
        construct(file, f"{sec}.bake", lambda **kw: dataclasses.replace(bake, **kw),
                  params_of(BakeSettings), t.get("bake", {}))
    return {name: dict(tiers[name]) for name in sorted(tiers)}
