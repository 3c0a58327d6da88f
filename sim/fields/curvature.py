"""Curvature-driven fields (Iben & O'Brien 2009, §3.2 and §4.2.3, Figs. 2, 4 and 15).

Curvatures come from the normal-cycle estimator of :mod:`sim.curvature` (the paper's
reference [4]).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..curvature import face_curvature_frames
from .base import StressField
from .directional import check_nonnegative, packed_outer

MEASURES = ("gaussian", "mean", "frobenius", "sum_squares")
# A mean measure below this (made dimensionless with the mesh size) is a flat surface:
# rounding in the dihedral angles, not curvature, so the scale is left at 1.
FLAT_TOL = 1e-9


def curvature_measure(k1: np.ndarray, k2: np.ndarray, measure: str) -> np.ndarray:
    """Scalar curvature measure per face (§4.2.3; Fig. 15 uses ``"sum_squares"``).

    ``"gaussian"`` |k1 k2|, ``"mean"`` |k1 + k2| / 2, ``"frobenius"`` √(k1² + k2²) (the
    Frobenius norm of the curvature tensor), ``"sum_squares"`` k1² + k2².  Absolute values
    make the measures usable as non-negative weights (saddles and concave regions count
    by their magnitude).  Units 1/length or 1/length² (gaussian, sum_squares).
    """
    if measure == "gaussian":
        return np.abs(k1 * k2)
    if measure == "mean":
        return 0.5 * np.abs(k1 + k2)
    if measure == "frobenius":
        return np.hypot(k1, k2)
    if measure == "sum_squares":
        return k1 * k1 + k2 * k2
    raise ValueError(f"measure: expected one of {MEASURES}, got {measure!r}")


@dataclass(frozen=True)
class CurvatureBias(StressField):
    """Stress biased by the curvature tensor (§3.2, §4.2.3, Fig. 2).

    ``σ += scale · K⁺`` with ``K⁺ = |k1| u1 u1ᵀ + |k2| u2 u2ᵀ`` in each face's frame
    (``u1, u2`` the principal directions).  The paper adds "the curvature tensor"; we use
    the absolute principal curvatures so that concave regions get tension like convex
    ones instead of compression (a departure: with signed curvatures a concave fold
    would never crack).  Tension along the maximum-curvature direction makes cracks run
    along the *minimum*-curvature direction — the vertical cracks along the angel's arm
    of Fig. 2.  Combine it with :class:`~sim.fields.uniform.UniformShrinkage` for the
    figure's "uniform tension with some bias".

    Parameters
    ----------
    scale : stress per unit curvature (stress units × length, ≥ 0), added once.
    rate : the same per unit simulated time (§3.1 step 3(b)(ii), ≥ 0).
    """

    scale: float = 1.0
    rate: float = 0.0

    def __post_init__(self):
        check_nonnegative("CurvatureBias", scale=self.scale, rate=self.rate)

    def _tensor(self, mesh, c: float) -> np.ndarray:
        k1, k2, u1, u2 = face_curvature_frames(mesh.positions, mesh.faces, mesh.frames,
                                               getattr(mesh, "period", None))
        return packed_outer(u1, c * np.abs(k1)) + packed_outer(u2, c * np.abs(k2))

    def initial_stress(self, mesh, rng):
        return None if self.scale == 0.0 else self._tensor(mesh, self.scale)

    def stress_rate(self, mesh, rng):
        return None if self.rate == 0.0 else self._tensor(mesh, self.rate)


@dataclass(frozen=True)
class CurvatureScale(StressField):
    """Separation tensor scaled by a curvature measure (§4.2.3, Figs. 4 and 15).

    ``separation_scale = (1 − strength) + strength · m / m̄`` with ``m`` the per-face
    :func:`curvature_measure` and ``m̄`` its area-weighted mean, so the mean scale is 1
    and ``strength`` blends from no effect (0) to pure proportionality (1): cracks
    concentrate where the curvature is high.  The paper multiplies by the measure
    itself; normalising by the mean keeps τ meaningful across mesh scales (our choice).
    On a flat mesh (``m̄ · size^p ≤ FLAT_TOL``, p the measure's order) the scale is 1.
    Adds no stress.

    Parameters
    ----------
    measure : ``"gaussian"``, ``"mean"``, ``"frobenius"`` (default) or ``"sum_squares"``.
    strength : blend in [0, 1].
    """

    measure: str = "frobenius"
    strength: float = 1.0

    def __post_init__(self):
        if self.measure not in MEASURES:
            raise ValueError(f"CurvatureScale.measure: expected one of {MEASURES}, "
                             f"got {self.measure!r}")
        if not (np.isfinite(self.strength) and 0.0 <= self.strength <= 1.0):
            raise ValueError(f"CurvatureScale.strength: expected a value in [0, 1], "
                             f"got {self.strength!r}")

    def separation_scale(self, mesh, rng):
        k1, k2, _, _ = face_curvature_frames(mesh.positions, mesh.faces, mesh.frames,
                                               getattr(mesh, "period", None))
        m = curvature_measure(k1, k2, self.measure)
        area = mesh.area
        mean = float(np.sum(area * m) / np.sum(area))
        order = 2 if self.measure in ("gaussian", "sum_squares") else 1
        if mean * mesh.size**order <= FLAT_TOL:
            return np.ones(mesh.n_faces)
        return (1.0 - self.strength) + self.strength * m / mean
