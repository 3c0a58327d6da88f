"""Declared parameter ranges (baker.pipeline.params): every bound, choice and None refused
or accepted as declared, with the field and what is allowed in the message."""

from __future__ import annotations

import math
from dataclasses import dataclass

import pytest

from baker.pipeline.params import check_params, param
from baker.pipeline.settings import BakeSettings


@dataclass(frozen=True)
class P:
    a: float = param(1.0, gt=0)
    b: int = param(2, ge=1, le=3)
    c: float = param(0.1, ge=0, lt=0.5)
    d: str = param("x", choices=("x", "y"))
    e: int | None = param(None, ge=0, optional=True)
    f: float = param(0.0, finite=True)

    def __post_init__(self):
        check_params(self)


@pytest.mark.parametrize("kw, message", [
    ({"a": 0.0}, "P.a: expected > 0, got 0.0"),
    ({"a": math.nan}, "P.a: expected > 0, got nan"),
    ({"a": math.inf}, "P.a: expected > 0, got inf"),
    ({"b": 4}, "P.b: expected a value in [1, 3], got 4"),
    ({"c": 0.5}, "P.c: expected a value in [0, 0.5), got 0.5"),
    ({"d": "z"}, "P.d: expected one of 'x', 'y', got 'z'"),
    ({"e": -1}, "P.e: expected None or ≥ 0, got -1"),
    ({"f": -math.inf}, "P.f: expected a finite value, got -inf"),
])
def test_values_outside_the_declared_ones_are_refused(kw, message):
    with pytest.raises(ValueError) as info:
        P(**kw)
    assert str(info.value) == message


def test_declared_values_are_accepted():
    P(a=1e-9, b=1, c=0.0, d="y", e=None, f=-1e30)
    P(b=3, e=0)
    s = BakeSettings(resolution=16, supersample=4, output_faces=None, padding_px=0)
    assert s.padding == 0 and BakeSettings(resolution=2048).padding == 16
    with pytest.raises(ValueError, match="BakeSettings.supersample: expected one of 1, 2, 4"):
        BakeSettings(supersample=3)
    with pytest.raises(ValueError, match="BakeSettings.min_gap: expected less than max_gap"):
        BakeSettings(max_gap=0.5, min_gap=0.5)
