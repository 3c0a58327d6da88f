"""Where a tile is cut open: the origin of the maps on the flat torus.

A tile's maps are one period of a function on the torus, and the simulation knows no
border (:mod:`sim.periodic`), so *where* the torus is cut into a rectangle is free.  The
issue's seam check compares the step across the cut (last column → first, last row →
first) with the mean step between neighbouring interior columns / rows; that is a
statistic of a single column pair, and a cut drawn at an arbitrary place sometimes runs
along a crack or through a junction, which triples its step without any seam (the
drawing itself is exact: the roll test of ``tests/baker/pipeline/test_tile.py``).

So the cut is chosen, deterministically, after the maps are drawn:

* For every map and axis the cyclic step profile ``s[c]`` = mean |t[c] − t[c−1]| over the
  other axis and the channels (:func:`cut_steps`): cutting before column c makes s[c] the
  step across the wrap and the mean of the others the interior step.  Rolling rows does not
  change a column's profile (it permutes each column), so the column and the row of the cut
  are chosen apart, each from one pass over the maps.
* The cut is the column (row) that minimises the worst ratio over all maps
  (:func:`choose_cut`); ties go to the lowest index.  That puts it where every map changes
  least across it — between cracks, not along one — and it is the check itself, measured
  exactly, not a proxy (a crack-mask density along the cut would miss the normal, curl
  and cell-id maps, whose steps do not follow the mask one to one).
* The maps are rolled by whole texels (:func:`roll_maps`, exact: a permutation of texels)
  and the crack record is moved by the same world offset (:func:`shift_record`): positions
  shifted and wrapped into the cell, the parameterisation in the cell's triangles
  recomputed (exact: affine), ids, crack edges and everything else unchanged.  Rolling the
  drawn maps instead of drawing twice keeps the cost to one pass over the maps (0.3 s at
  2048²), and the shipped record drawn again with the border at the map's border gives the
  shipped maps (the tests check that, and that it catches a drawing seam), so
  ``cracks.json``, the time-lapse frames and the maps agree texel for texel.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping

import numpy as np

from sim import SimResult, periodic

from .maps import BakedMap

#: Interior steps at or below this mean the map is flat along that axis: it has no say.
FLAT = 1e-9


def cut_steps(texels: np.ndarray, axis: int) -> np.ndarray:
    """(n,) float64: ``s[c]`` = mean |t[c] − t[c−1]| along ``axis`` of ``texels`` (H, W[, C])
    (indices cyclic: ``s[0]`` is the step across the wrap), the mean taken over the other
    axis and the channels."""
    t = np.asarray(texels)
    t = t[..., None] if t.ndim == 2 else t
    other = 1 - axis
    inner = np.abs(np.diff(t, axis=axis)).mean(axis=(other, 2), dtype=np.float64)
    wrap = np.abs(np.take(t, 0, axis=axis).astype(np.float64)
                  - np.take(t, -1, axis=axis)).mean()
    return np.concatenate([[wrap], inner])


def cut_ratios(steps: np.ndarray) -> np.ndarray | None:
    """(n,) the seam check's ratio — step across the wrap / mean interior step — for a cut
    before each index of the cyclic profile ``steps`` (:func:`cut_steps`); None for a flat
    map."""
    n = steps.shape[0]
    interior = (steps.sum() - steps) / (n - 1)
    if interior.max() <= FLAT:
        return None
    return steps / np.maximum(interior, FLAT)


def choose_cut(maps: Iterable[np.ndarray]) -> tuple[int, int]:
    """(row, column) of the cut: for each axis the index whose worst ratio over ``maps``
    (texel arrays of one shape, (H, W[, C])) is smallest, the lowest on ties; (0, 0) when
    every map is flat."""
    worst: list[np.ndarray | None] = [None, None]
    for t in maps:
        for axis in (0, 1):
            r = cut_ratios(cut_steps(t, axis))
            if r is not None:
                worst[axis] = r if worst[axis] is None else np.maximum(worst[axis], r)
    return tuple(0 if w is None else int(np.argmin(w)) for w in worst)


def roll_maps(maps: Mapping[str, BakedMap], cut: tuple[int, int]) -> dict[str, BakedMap]:
    """Every map with row ``cut[0]`` and column ``cut[1]`` moved to the origin."""
    return {k: dataclasses.replace(m, texels=roll(m.texels, cut)) for k, m in maps.items()}


def roll(texels: np.ndarray, cut: tuple[int, int]) -> np.ndarray:
    """(H, W, …) ``texels`` rolled so that texel ``cut`` (row, column) becomes (0, 0)."""
    if cut == (0, 0):
        return texels
    return np.ascontiguousarray(np.roll(texels, (-cut[0], -cut[1]), axis=(0, 1)))


def shift_record(res: SimResult, cut: tuple[int, int], hw: tuple[int, int]) -> SimResult:
    """The crack record moved with maps of (H, W) texels cut at ``cut`` (row, column): every
    position shifted by −(column · Lx / W, row · Ly / H), wrapped into the cell, and
    re-parameterised in the cell's triangles (:func:`sim.periodic.parameterise`); the
    topology, crack edges, ids, stresses and displacements are unchanged (translation
    invariant)."""
    if cut == (0, 0):
        return res
    lx, ly = res.period
    pos = res.positions.copy()
    pos[:, 0] -= cut[1] * lx / hw[1]
    pos[:, 1] -= cut[0] * ly / hw[0]
    pos = periodic.wrap(pos, res.period)
    fp, bary = periodic.parameterise(pos, res.faces, res.period)
    return dataclasses.replace(res, positions=pos, face_param=fp, corner_bary=bary)
