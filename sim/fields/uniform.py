"""Uniform shrinkage / tension ``c δ`` (Iben & O'Brien 2009, §3.2, §4.2)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import StressField, packed_isotropic


@dataclass(frozen=True)
class UniformShrinkage(StressField):
    """Isotropic tension ``c δ`` added to every element.

    Parameters
    ----------
    initial : float — c of the initial stress (stress units, same as τ).
    rate : float — c added per unit simulated time during relaxation (glaze, Figs. 5–6).
    jitter : float — relative per-face magnitude noise, ``c·(1 + jitter·N(0, 1))``: the
        paper avoids identically uniform fields (§4.2); 0 gives an exactly uniform field.
        (Spatially correlated noise is a separate field.)
    """

    initial: float = 1.0
    rate: float = 0.0
    jitter: float = 0.0

    def __post_init__(self):
        if self.initial < 0 or self.rate < 0:
            raise ValueError(f"UniformShrinkage: expected initial ≥ 0 and rate ≥ 0, got "
                             f"initial={self.initial}, rate={self.rate}")
        if not 0 <= self.jitter < 1:
            raise ValueError(f"UniformShrinkage.jitter: expected in [0, 1), got {self.jitter}")

    def _values(self, c: float, m: int, rng: np.random.Generator) -> np.ndarray:
        if self.jitter == 0.0:
            return np.full(m, c)
        return c * np.clip(1.0 + self.jitter * rng.standard_normal(m), 0.0, None)

    def initial_stress(self, mesh, rng):
        if self.initial == 0.0:
            return None
        return packed_isotropic(self._values(self.initial, mesh.n_faces, rng), mesh.n_faces)

    def stress_rate(self, mesh, rng):
        if self.rate == 0.0:
            return None
        return packed_isotropic(self._values(self.rate, mesh.n_faces, rng), mesh.n_faces)
