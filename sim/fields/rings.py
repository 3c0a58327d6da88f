"""Circular ("tree ring") stress around an axis (Iben & O'Brien 2009, §4.2.1, Fig. 8)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import StressField
from .directional import as_point, as_unit_vector, check_nonnegative, packed_outer, to_face_frame

# Faces whose centroid is closer than this to the axis (× mesh size) have no ring direction.
AXIS_TOL = 1e-9


def hoop_directions(points: np.ndarray, center, axis) -> tuple[np.ndarray, np.ndarray]:
    """Unit hoop directions ``t = â × r̂`` around an axis, and the distances ``|r|``.

    Parameters
    ----------
    points : (M, 3) world points.  center : (3,) a point on the axis.
    axis : (3,) unit axis direction.

    Returns
    -------
    t : (M, 3) unit hoop directions (zero where ``|r| = 0``).
    radius : (M,) distances to the axis, ``r = (c − p) − ((c − p)·â) â``.
    """
    a = np.asarray(axis, dtype=np.float64)
    rel = points - np.asarray(center, dtype=np.float64)
    r = rel - (rel @ a)[:, None] * a
    radius = np.linalg.norm(r, axis=1)
    rhat = np.divide(r, radius[:, None], out=np.zeros_like(r),
                     where=radius[:, None] > 0)
    return np.cross(a, rhat), radius


@dataclass(frozen=True)
class Rings(StressField):
    """Tension along circles around an axis — the sawn end of a log (Fig. 8).

    At each face centroid ``c`` the radial vector is ``r = (c − p) − ((c − p)·â) â`` and the
    hoop direction ``t = â × r̂``; ``σ += magnitude · v vᵀ`` with ``v = Eᵀ t`` (Eq. 10).
    Cracks open across the largest tension, so they run radially, perpendicular to the
    rings, as in the photograph of Fig. 8.

    On a face whose normal is the axis (the sawn end) ``v`` is exactly Eq. 13's
    perpendicular of the in-plane radial direction, which is what §4.2.1 prescribes.  On
    other faces we keep the world hoop direction and project it (``|v| ≤ 1``), so the
    field still follows the rings where the surface is tilted — an extension of the
    paper, which shows only the flat end.  Faces within ``AXIS_TOL × mesh.size`` of the
    axis have no ring direction and get no added stress.

    Parameters
    ----------
    center : (3,) a point on the axis (the tree's pith).
    axis : (3,) axis direction (the trunk; normalised here).
    magnitude : stress added to the initial stress (stress units, ≥ 0).
    rate : the same per unit simulated time (≥ 0).
    """

    center: tuple[float, float, float]
    axis: tuple[float, float, float]
    magnitude: float = 1.0
    rate: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "center", as_point("Rings", "center", self.center))
        object.__setattr__(self, "axis", as_unit_vector("Rings", "axis", self.axis))
        check_nonnegative("Rings", magnitude=self.magnitude, rate=self.rate)

    def _tensor(self, mesh, c: float) -> np.ndarray:
        t, radius = hoop_directions(mesh.centroids(), self.center, self.axis)
        t[radius <= AXIS_TOL * mesh.size] = 0.0
        return packed_outer(to_face_frame(mesh.frames, t), c)

    def initial_stress(self, mesh, rng):
        return None if self.magnitude == 0.0 else self._tensor(mesh, self.magnitude)

    def stress_rate(self, mesh, rng):
        return None if self.rate == 0.0 else self._tensor(mesh, self.rate)
