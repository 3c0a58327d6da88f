"""Declared ranges of parameter dataclasses: ``x: float = param(1.0, gt=0)`` records the
allowed values with the field, :func:`check_params` enforces them in ``__post_init__`` and
names the field and what is allowed (``BakeSettings.max_gap: expected > 0, got -1``).
Non-finite numbers are refused wherever a bound is given (NaN fails every comparison)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields


@dataclass(frozen=True)
class Allowed:
    """What a parameter may be: bounds (``gt``/``ge``/``lt``/``le``), a set of ``choices``,
    ``finite`` (any finite number), and whether None is allowed (``optional``)."""

    gt: float | None = None
    ge: float | None = None
    lt: float | None = None
    le: float | None = None
    choices: tuple | None = None
    finite: bool = False
    optional: bool = False

    def accepts(self, v) -> bool:
        if v is None:
            return self.optional
        if self.choices is not None:
            return v in self.choices
        bounded = any(b is not None for b in (self.gt, self.ge, self.lt, self.le))
        if (bounded or self.finite) and not math.isfinite(v):
            return False
        return ((self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
                and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le))

    def describe(self) -> str:
        if self.choices is not None:
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            lo = f"[{self.ge:g}" if self.ge is not None else f"({self.gt:g}" \
                if self.gt is not None else None
            hi = f"{self.le:g}]" if self.le is not None else f"{self.lt:g})" \
                if self.lt is not None else None
            if lo and hi:
                text = f"a value in {lo}, {hi}"
            elif lo:
                text = ("≥ " if lo[0] == "[" else "> ") + lo[1:]
            elif hi:
                text = ("≤ " if hi[-1] == "]" else "< ") + hi[:-1]
            else:
                text = "a finite value"
        return f"None or {text}" if self.optional else text


class FieldError(ValueError):
    """A value refused by a check across fields (``__post_init__``) that knows which field is
    wrong: ``field`` names it, so a caller need not guess which of the fields involved to
    blame (the preset loader names ``section.field``)."""

    def __init__(self, message: str, field: str):
        super().__init__(message)
        self.field = field


def param(default, *, gt=None, ge=None, lt=None, le=None, choices=None, finite=False,
          optional=False):
    """A dataclass field with ``default`` and the values it allows (see :class:`Allowed`)."""
    return field(default=default, metadata={"allowed": Allowed(gt, ge, lt, le, choices,
                                                               finite, optional)})


def check_params(obj) -> None:
    """ValueError ``<Class>.<field>: expected <allowed>, got <value>`` for the first field
    of the dataclass ``obj`` outside its declared values."""
    for f in fields(obj):
        allowed = f.metadata.get("allowed")
        value = getattr(obj, f.name)
        if allowed is not None and not allowed.accepts(value):
            raise ValueError(f"{type(obj).__name__}.{f.name}: expected {allowed.describe()}, "
                             f"got {value!r}")
