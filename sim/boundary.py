"""Fixed-boundary selectors for ``CrackMesh(fixed=...)`` (Iben & O'Brien 2009, §4.1).

A fixed boundary vertex has zero net force during relaxation (§4.1); the glaze of
Fig. 5 is fixed where it meets the cup's base, so cracks meet that rim at right angles.
:class:`~sim.mesh.CrackMesh` honours the flag on open-boundary vertices only.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np


def boundary_vertices(faces, n_vertices: int | None = None) -> np.ndarray:
    """Vertices on an open boundary (an edge used by exactly one face).

    Parameters
    ----------
    faces : (M, 3) int — triangles.
    n_vertices : N, the length of the result (default ``faces.max() + 1``).

    Returns
    -------
    (N,) bool.
    """
    f = np.asarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"faces: expected shape (M, 3), got {f.shape}")
    n = int(f.max()) + 1 if n_vertices is None else int(n_vertices)
    e = np.sort(np.stack([f, np.roll(f, -1, axis=1)], -1).reshape(-1, 2), axis=1)
    uniq, counts = np.unique(e, axis=0, return_counts=True)
    out = np.zeros(n, bool)
    out[uniq[counts == 1].ravel()] = True
    return out


@dataclass(frozen=True)
class BelowHeight:
    """Open-boundary vertices with ``position[axis] ≤ height`` (Fig. 5: the cup's base).

    Parameters
    ----------
    height : threshold coordinate (mesh units).
    axis : 0, 1 or 2 (x, y, z; default z).
    """

    height: float
    axis: int = 2

    def __post_init__(self):
        if not np.isfinite(self.height):
            raise ValueError(f"BelowHeight.height: expected a finite coordinate, got "
                             f"{self.height!r}")
        if self.axis not in (0, 1, 2):
            raise ValueError(f"BelowHeight.axis: expected 0, 1 or 2, got {self.axis!r}")


Selector = Union[str, BelowHeight, Sequence[int], np.ndarray]


def fixed_mask(positions, faces, selector: Selector) -> np.ndarray:
    """The ``fixed`` mask for :class:`~sim.mesh.CrackMesh` from a selector.

    Parameters
    ----------
    positions : (N, 3) float.  faces : (M, 3) int.
    selector :
        * ``"open"`` — every open-boundary vertex;
        * :class:`BelowHeight` — open-boundary vertices at or below a height;
        * a sequence/array of vertex indices in [0, N) (interior ones are allowed but
          ignored by CrackMesh), or a boolean array of shape (N,) used as is.

    Returns
    -------
    (N,) bool.
    """
    pos = np.asarray(positions, dtype=np.float64)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"positions: expected shape (N, 3), got {pos.shape}")
    n = pos.shape[0]
    if isinstance(selector, str):
        if selector != "open":
            raise ValueError(f"selector: expected 'open', a BelowHeight or vertex indices, "
                             f"got {selector!r}")
        return boundary_vertices(faces, n)
    if isinstance(selector, BelowHeight):
        return boundary_vertices(faces, n) & (pos[:, selector.axis] <= selector.height)
    idx = np.asarray(selector)
    if idx.dtype == bool:
        if idx.shape != (n,):
            raise ValueError(f"selector: expected a boolean mask of shape ({n},), got "
                             f"{idx.shape}")
        return idx.copy()
    if idx.size == 0:
        return np.zeros(n, bool)
    if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer):
        raise ValueError(f"selector: expected a 1-D sequence of integer vertex indices, got "
                         f"dtype {idx.dtype}, shape {idx.shape}")
    if idx.min() < 0 or idx.max() >= n:
        raise ValueError(f"selector: expected vertex indices in [0, {n}), got "
                         f"[{idx.min()}, {idx.max()}]")
    out = np.zeros(n, bool)
    out[idx] = True
    return out
