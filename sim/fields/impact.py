"""Impact stress: radial plus stronger concentric tension (Iben & O'Brien 2009, §4.2.2,
Eqs. 11–13, Fig. 3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import StressField
from .directional import as_point, check_nonnegative, packed_outer, perp, to_face_frame

FALLOFFS = ("cosine", "paper")
# Faces whose centroid is closer than this to the impact point (× mesh size) have no
# radial direction.
CENTRE_TOL = 1e-9


def impact_weight(d: np.ndarray, radius: float, falloff: str = "cosine") -> np.ndarray:
    """Falloff weight ``w(d)`` of Eq. 11, zero for ``d ≥ radius``.

    Parameters
    ----------
    d : (M,) distances from the impact point (mesh units).
    radius : impact radius r (mesh units, > 0).
    falloff : ``"paper"`` — ``w = 2 cos(d / r)``, Eq. 11 exactly as printed; it does not
        reach zero at the rim (``2 cos 1 ≈ 1.08``), so the stress jumps there.
        ``"cosine"`` — ``w = 2 cos(π d / (2 r))``: our default, a departure from the
        printed equation that matches the text ("decreases to zero at the edge of the
        impact radius"); both are 2 at the centre.
    """
    d = np.asarray(d, dtype=np.float64)
    x = d / radius
    w = 2.0 * np.cos(x if falloff == "paper" else 0.5 * np.pi * x)
    return np.where(d < radius, w, 0.0)


@dataclass(frozen=True)
class Impact(StressField):
    """Low-velocity impact on glass (§4.2.2, Fig. 3), added to the initial stress.

    For each face centroid ``c`` at distance ``d = |c − p| < r``:

    * ``v_rad = w(d) (c − p)/|c − p|`` (Eq. 12, ``w`` from Eq. 11, see
      :func:`impact_weight`), expressed in the face frame: ``v'_rad = Eᵀ v_rad``;
    * ``v_circ = concentric · (v'_rad)^⊥`` (Eq. 13, ⊥ the in-plane 90° rotation);
    * ``σ += magnitude (v'_rad v'_radᵀ + v_circ v_circᵀ)`` (Eq. 10, twice).

    The concentric tension is ``concentric²`` (1.5625 for the paper's 1.25) times the
    radial one, so radial cracks (across the concentric tension) form first.  Faces
    outside the radius get nothing; a face whose centroid is at the impact point (within
    ``CENTRE_TOL × mesh.size``) has no radial direction and gets nothing either.
    Several impacts are several Impact fields in one run: their stresses add.

    Parameters
    ----------
    point : (3,) impact point p (world).
    radius : r, radius of the affected region (mesh units, > 0).
    magnitude : stress scale (stress units, ≥ 0); the radial tension at the centre is
        ``4 · magnitude`` (w = 2).
    concentric : the factor 1.25 of Eq. 13 (≥ 0).
    falloff : ``"cosine"`` (default, reaches zero at the rim) or ``"paper"`` (Eq. 11 as
        printed); see :func:`impact_weight`.
    """

    point: tuple[float, float, float]
    radius: float
    magnitude: float = 1.0
    concentric: float = 1.25
    falloff: str = "cosine"

    def __post_init__(self):
        object.__setattr__(self, "point", as_point("Impact", "point", self.point))
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"Impact.radius: expected a finite radius > 0, got {self.radius!r}")
        check_nonnegative("Impact", magnitude=self.magnitude, concentric=self.concentric)
        if self.falloff not in FALLOFFS:
            raise ValueError(f"Impact.falloff: expected one of {FALLOFFS}, got {self.falloff!r}")

    def initial_stress(self, mesh, rng):
        if self.magnitude == 0.0:
            return None
        rel = mesh.centroids() - np.asarray(self.point)
        d = np.linalg.norm(rel, axis=1)
        w = impact_weight(d, self.radius, self.falloff)
        w[d <= CENTRE_TOL * mesh.size] = 0.0
        u = np.divide(rel, d[:, None], out=np.zeros_like(rel), where=d[:, None] > 0)
        v_rad = to_face_frame(mesh.frames, w[:, None] * u)  # Eq. 12, in the face frame
        v_circ = self.concentric * perp(v_rad)  # Eq. 13
        return packed_outer(v_rad, self.magnitude) + packed_outer(v_circ, self.magnitude)
