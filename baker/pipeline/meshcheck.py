"""Validation of triangle-mesh arrays at the baker's public boundary."""

from __future__ import annotations

import numpy as np


def checked_mesh(positions, faces, pos_name: str = "positions", faces_name: str = "faces"
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) float64 positions and (M, 3) int64 faces, or ValueError naming the array."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    fcs = np.asarray(faces)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise ValueError(f"{pos_name}: expected an (N, 3) float array, got shape {pos.shape}")
    if fcs.ndim != 2 or fcs.shape[1] != 3 or fcs.shape[0] == 0:
        raise ValueError(f"{faces_name}: expected an (M, 3) int array with M ≥ 1, "
                         f"got shape {fcs.shape}")
    if not np.issubdtype(fcs.dtype, np.integer):
        raise ValueError(f"{faces_name}: expected integer vertex indices, got dtype {fcs.dtype}")
    fcs = np.ascontiguousarray(fcs, dtype=np.int64)
    if fcs.min() < 0 or fcs.max() >= pos.shape[0]:
        raise ValueError(f"{faces_name}: expected indices in [0, {pos.shape[0]}), "
                         f"got [{fcs.min()}, {fcs.max()}]")
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"{pos_name}: expected finite coordinates, found NaN or inf")
    return pos, fcs
