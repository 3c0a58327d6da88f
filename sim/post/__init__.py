"""Post-processing of a simulation result (Iben & O'Brien 2009, §5).

Every function takes a :class:`~sim.mesh.SimResult` (plus parameters) and returns a new
frozen dataclass of arrays; nothing here reads or writes files or renders.

* :func:`widen`, :func:`widen_to` — gap widening by the accumulated displacement (Eq. 15),
  optionally shaped (:func:`shaped_displacement`: smooth, tip-tapered openings).
* :func:`side_walls` — walls from the widened rims down to the offset crack line.
* :func:`curl` — lift crack rims and their neighbourhood (Fig. 13).
* :func:`thin_crack_data` — per-corner crack distances for thin-line shading (glaze).
* :func:`cells` — crack-bounded regions of faces.

>>> from sim import CrackMesh, SimParams, UniformShrinkage, simulate, primitives, post
>>> pos, faces = primitives.plane(30, rng=1)
>>> res = simulate(CrackMesh(pos, faces), SimParams(), [UniformShrinkage(1.0)], seed=1)
>>> wide = post.widen_to(res, max_gap=0.02)
>>> walls = post.side_walls(res, wide, depth=0.01)
"""

from .cells import cells
from .curl import Curl, curl
from .gaps import (GapShape, Widened, crack_openings, open_boundary_hold, shaped_displacement,
                   surface_displacement, vertex_normals, widen, widen_to)
from .thin import ThinCracks, point_segment_distance, thin_crack_data
from .walls import Walls, side_walls

__all__ = [
    "Curl", "GapShape", "ThinCracks", "Walls", "Widened", "cells", "crack_openings", "curl",
    "open_boundary_hold", "point_segment_distance", "shaped_displacement", "side_walls",
    "surface_displacement", "thin_crack_data", "vertex_normals", "widen", "widen_to",
]
