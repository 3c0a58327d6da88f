"""The stress-field interface (Iben & O'Brien 2009, §4.2)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..mesh import CrackMesh


class StressField:
    """A heuristic stress field.

    Subclasses override either method or both.  Both receive the live
    :class:`~sim.mesh.CrackMesh` (read only: frames, centroids, normals, areas, the
    parameterisation) and the run's seeded generator, and return a packed stress array
    of shape (M, 3) in each face's frame, or None for "nothing".

    * :meth:`initial_stress` is added once, before the first relaxation (§3.1 step 1).
    * :meth:`stress_rate` is added every relaxation step, scaled by the step Δt, i.e.
      it is a stress per unit simulated time (§3.1 step 3(b)(ii), e.g. glaze tension).
      It is evaluated once per pass; faces created by cracks inherit their parent's rate.
    * :meth:`separation_scale` returns a per-face multiplier (M,) of the separation
      tensor (§4.2.3, e.g. a curvature measure); a node uses the area-weighted mean of
      its faces' values.  Scales of several fields multiply.  Faces created by cracks
      inherit their parent's value.
    """

    def initial_stress(self, mesh: "CrackMesh", rng: np.random.Generator) -> np.ndarray | None:
        return None

    def stress_rate(self, mesh: "CrackMesh", rng: np.random.Generator) -> np.ndarray | None:
        return None

    def separation_scale(self, mesh: "CrackMesh", rng: np.random.Generator) -> np.ndarray | None:
        return None


def packed_isotropic(value: np.ndarray | float, n_faces: int) -> np.ndarray:
    """``value · δ`` per face, packed (M, 3): (value, value, 0)."""
    out = np.zeros((n_faces, 3))
    out[:, 0] = value
    out[:, 1] = value
    return out
