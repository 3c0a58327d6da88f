"""Directional stress ``σ' = σ + v_d v_dᵀ`` (Iben & O'Brien 2009, §4.2.1, Eq. 10).

Also the small per-face vector helpers every directional field uses: project a world
vector into each face's frame, the in-plane perpendicular (Eq. 13's ``⊥``) and the packed
outer product (Eq. 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import StressField

# A direction shorter than this (relative to its input scale) has no usable orientation.
MIN_DIRECTION_NORM = 1e-12


def as_unit_vector(owner: str, name: str, value) -> tuple[float, float, float]:
    """Validate a world 3-vector and return it normalised (raises ValueError)."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{owner}.{name}: expected a finite 3-vector (x, y, z), got {value!r}")
    n = float(np.linalg.norm(v))
    if n <= MIN_DIRECTION_NORM:
        raise ValueError(f"{owner}.{name}: expected a non-zero vector, got {value!r}")
    return tuple(float(x) for x in v / n)


def as_point(owner: str, name: str, value) -> tuple[float, float, float]:
    """Validate a world point (finite 3-vector) and return it as a tuple of floats."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{owner}.{name}: expected a finite point (x, y, z), got {value!r}")
    return tuple(float(x) for x in v)


def check_nonnegative(owner: str, **values: float) -> None:
    """Raise ValueError unless every named value is finite and ≥ 0."""
    for name, x in values.items():
        if not (np.isfinite(x) and x >= 0):
            raise ValueError(f"{owner}.{name}: expected a finite value ≥ 0, got {x!r}")


def to_face_frame(frames: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """World vectors expressed in each face's frame, ``v = Eᵀ w``.

    Parameters
    ----------
    frames : (M, 3, 2) float64 — orthonormal in-plane frames ``E = [e1 e2]``.
    vectors : (M, 3) or (3,) float64 — world vectors (any units).

    Returns
    -------
    (M, 2) float64 — the in-plane components; the normal component is dropped, so
    ``|v| = |w| sin(angle between w and the normal)``.
    """
    w = np.broadcast_to(np.asarray(vectors, dtype=np.float64), (frames.shape[0], 3))
    return np.einsum("mki,mk->mi", frames, w)


def perp(v: np.ndarray) -> np.ndarray:
    """In-plane 90° rotation ``(x, y) ↦ (−y, x)`` in each face frame (Eq. 13's ⊥), (M, 2)."""
    return np.stack([-v[:, 1], v[:, 0]], axis=1)


def packed_outer(v: np.ndarray, scale: np.ndarray | float = 1.0) -> np.ndarray:
    """``scale · v vᵀ`` per face, packed (σ11, σ22, σ12), shape (M, 3) (Eq. 10).

    Parameters
    ----------
    v : (M, 2) float64 — in-frame vectors.
    scale : float or (M,) float64.
    """
    s = np.asarray(scale, dtype=np.float64)
    out = np.stack([v[:, 0] * v[:, 0], v[:, 1] * v[:, 1], v[:, 0] * v[:, 1]], axis=1)
    return out * (s[:, None] if s.ndim else s)


@dataclass(frozen=True)
class Directional(StressField):
    """A uniform directional stress (§4.2.1, Eq. 10): ``σ += magnitude · v vᵀ``.

    ``v = Eᵀ d̂`` is the unit world direction projected into each face's frame, so faces
    whose plane does not contain ``d̂`` receive less (``|v| = sin ∠(d̂, n)``) and faces
    whose normal is ``d̂`` receive nothing.

    Cracks open perpendicular to the largest tension, i.e. they run *perpendicular to
    ``direction``*.  For wood cracking along the grain (Fig. 7) pass the direction
    **perpendicular to the grain** — or use :meth:`across_grain`.

    Parameters
    ----------
    direction : (3,) world direction of the tension (normalised here; non-zero).
    magnitude : stress added once to the initial stress (stress units, ≥ 0).
    rate : the same stress added per unit simulated time (:meth:`stress_rate`, ≥ 0).
    """

    direction: tuple[float, float, float]
    magnitude: float = 1.0
    rate: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "direction",
                           as_unit_vector("Directional", "direction", self.direction))
        check_nonnegative("Directional", magnitude=self.magnitude, rate=self.rate)

    @classmethod
    def across_grain(cls, grain, normal, magnitude: float = 1.0,
                     rate: float = 0.0) -> "Directional":
        """Tension perpendicular to the grain, in the plane of a surface (Fig. 7).

        Parameters
        ----------
        grain : (3,) world direction of the wood grain (cracks will run along it).
        normal : (3,) normal of the (flat or roughly flat) surface.
        magnitude, rate : as for :class:`Directional`.

        The direction is ``n̂ × ĝ``: perpendicular to both the grain and the normal.
        """
        g = np.asarray(as_unit_vector("Directional.across_grain", "grain", grain))
        n = np.asarray(as_unit_vector("Directional.across_grain", "normal", normal))
        d = np.cross(n, g)
        if np.linalg.norm(d) <= 1e-9:
            raise ValueError("Directional.across_grain: expected a grain direction not "
                             f"parallel to the normal, got grain={grain!r}, normal={normal!r}")
        return cls(tuple(d), magnitude, rate)

    def _tensor(self, mesh, c: float) -> np.ndarray:
        return packed_outer(to_face_frame(mesh.frames, np.asarray(self.direction)), c)

    def initial_stress(self, mesh, rng):
        return None if self.magnitude == 0.0 else self._tensor(mesh, self.magnitude)

    def stress_rate(self, mesh, rng):
        return None if self.rate == 0.0 else self._tensor(mesh, self.rate)
