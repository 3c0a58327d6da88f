"""Drawing a periodic (flat-torus) simulation into maps of the tile itself.

A tile's maps cover the tile [0, Lx) × [0, Ly) once: ``uv = position / (Lx, Ly)`` (glTF
convention, image row 0 at y = 0).  S lives on a flat torus, so a face across the wrap has
corners on opposite sides of the tile; each face is drawn at its *unwrapped* corners (the
periodic images nearest its first corner) and, where it reaches past the tile, again
shifted by whole tiles (offsets in {−1, 0, 1}²), so the rasteriser wraps: every texel
near a border is covered by the face that covers it on the torus.  Supersampling is a
per-texel box filter and needs no wrap; the steps that look at neighbouring texels (the
fill of uncovered texels here, the AO blur in :func:`baker.pipeline.maps.finish_maps`)
wrap too, so no map has a seam and no padding is needed.

The unwrapped corners become a parameter mesh of their own (:func:`unwrapped_param_mesh`:
one parameter face per S face, three UVs each), so the ordinary assembly
(:func:`baker.pipeline.assembly.surface_and_walls`) maps S into the tile exactly as it
maps S into an atlas.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from sim import SimResult

from .assembly import minimum_image, unwrap_corners
from .output_mesh import OutputMesh
from .tangents import TangentFrames

#: The tile's tangent frame (tile coordinates: x right, y = v down the image, z up):
#: tangent +x (u), bitangent −y (−v: "up" in the image, as baker.pipeline.tangents), normal +z.
TILE_FRAME = (np.array([1.0, 0.0, 0.0]), np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]))
#: Offsets of the periodic copies of a face, in tiles.
OFFSETS = tuple((i, j) for j in (-1, 0, 1) for i in (-1, 0, 1) if (i, j) != (0, 0))


def unwrapped_param_mesh(res: SimResult, period: tuple[float, float]
                         ) -> tuple[OutputMesh, SimResult]:
    """A parameter mesh for drawing S into the tile, and S re-parameterised on it.

    Returns (L, res'): L has one face per S face with its own three vertices at the face's
    unwrapped corners (:func:`baker.pipeline.assembly.unwrap_corners`), UVs =
    corners / period (a face across the wrap reaches past [0, 1]), and the constant tile
    frame :data:`TILE_FRAME`; res' is ``res`` with ``face_param`` = its own face and
    identity barycentrics, so ``uv = Σ b_j uv_L[j]`` gives each corner's unwrapped UV.
    """
    faces = res.faces
    m = faces.shape[0]
    corners = unwrap_corners(res.positions[faces], period).reshape(-1, 3)
    own = np.arange(3 * m, dtype=np.int64).reshape(m, 3)
    uv = corners[:, :2] / np.asarray(period, np.float64)
    k = 3 * m
    T, B, N = TILE_FRAME
    frames = TangentFrames(np.tile(N, (k, 1)),
                           np.tile(np.append(T, -1.0), (k, 1)),  # T × B = −N: mirrored
                           np.tile(B, (k, 1)))
    L = OutputMesh(corners, own, own, uv, np.arange(k, dtype=np.int64), frames)
    res2 = dataclasses.replace(res, face_param=np.arange(m, dtype=np.int64),
                               corner_bary=np.broadcast_to(np.eye(3), (m, 3, 3)).copy())
    return L, res2


def periodic_copies(uv: np.ndarray, attributes: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Unshared triangles ``uv`` (3T, 2) with their ``attributes`` (3T, C), plus a copy
    shifted by every offset of :data:`OFFSETS` for each triangle that the shift brings
    (partly) into [0, 1]²: what the rasteriser needs to wrap.

    Each copy is placed right after its triangle, so where triangles overlap (walls over
    the surface) the same one wins wherever the tile's border is drawn ("the later face
    wins", :func:`baker.pipeline.raster.rasterize`).
    """
    tri = uv.reshape(-1, 3, 2)
    att = attributes.reshape(tri.shape[0], 3, -1)
    lo, hi = tri.min(axis=1), tri.max(axis=1)
    uvs, atts = [tri], [att]
    owner = [np.arange(tri.shape[0])]
    for off in OFFSETS:
        o = np.asarray(off, np.float64)
        sel = np.all((lo + o < 1.0) & (hi + o > 0.0), axis=1)
        if sel.any():
            uvs.append(tri[sel] + o)
            atts.append(att[sel])
            owner.append(np.flatnonzero(sel))
    order = np.argsort(np.concatenate(owner), kind="stable")
    return (np.concatenate(uvs)[order].reshape(-1, 2),
            np.concatenate(atts)[order].reshape(-1, attributes.shape[1]))


def periodic_segments(points: np.ndarray, segments: np.ndarray, values: np.ndarray,
                      margin: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Line segments (points (P, 2) in UV, (S, 2) indices, (S, C) values) plus a copy of
    every segment within ``margin`` (UV units: half the line width and a texel) of the
    tile after a shift of :data:`OFFSETS`."""
    a, b = points[segments[:, 0]], points[segments[:, 1]]
    lo, hi = np.minimum(a, b) - margin, np.maximum(a, b) + margin
    pa, pb, vals = [a], [b], [values]
    for off in OFFSETS:
        o = np.asarray(off, np.float64)
        sel = np.all((lo + o < 1.0) & (hi + o > 0.0), axis=1)
        if sel.any():
            pa.append(a[sel] + o)
            pb.append(b[sel] + o)
            vals.append(values[sel])
    a, b = np.concatenate(pa), np.concatenate(pb)
    pts = np.stack([a, b], axis=1).reshape(-1, 2)
    return pts, np.arange(pts.shape[0], dtype=np.int64).reshape(-1, 2), np.concatenate(vals)


def fill_uncovered(values: np.ndarray, coverage: np.ndarray, background: np.ndarray,
                   reach_px: int) -> np.ndarray:
    """``values`` (H, W, C) with each texel no sample covered (slivers between a gap's
    rim and its wall) given a covered neighbour's value on the torus (the maps wrap, so
    the neighbour may be across the border), growing one texel ring per step up to
    ``reach_px`` steps; ``background`` beyond.  A tile is covered everywhere else, so
    this is not padding, and the work is proportional to the holes (a handful of texels),
    not to the map: a distance transform of the whole map took 2 s at 2048².

    Each step, every empty texel next to a filled one (4-neighbourhood, in the fixed
    order right, left, down, up) copies the first such neighbour's value: deterministic,
    and the nearest filled texel in the 4-neighbour (taxicab) metric.
    """
    out = values.copy()
    filled = coverage > 0
    h, w = filled.shape
    ys, xs = np.nonzero(~filled)
    for _ in range(int(max(1, reach_px))):
        if ys.size == 0:
            break
        got = np.zeros(ys.size, bool)
        src_y, src_x = ys.copy(), xs.copy()
        for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
            ny, nx = (ys + dy) % h, (xs + dx) % w
            take = ~got & filled[ny, nx]
            src_y[take], src_x[take] = ny[take], nx[take]
            got |= take
        out[ys[got], xs[got]] = out[src_y[got], src_x[got]]
        filled[ys[got], xs[got]] = True
        ys, xs = ys[~got], xs[~got]
    out[ys, xs] = background
    return out


def tile_uv(points: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """(P, 2) UVs of tile positions (P, ≥2): ``(x / Lx, y / Ly)``, wrapped into [0, 1)."""
    return np.mod(points[:, :2] / np.asarray(period, np.float64), 1.0)


def wrap_offsets(a: np.ndarray, b: np.ndarray, period: tuple[float, float]) -> np.ndarray:
    """(E, 2) int: the whole tiles to add to ``b`` (E, ≥2) to reach the periodic image of
    ``b`` nearest ``a`` — (0, 0) for an edge that does not cross the border."""
    d = b[:, :2] - a[:, :2]
    md = minimum_image(np.pad(d, ((0, 0), (0, 1))), period)[:, :2]
    return np.rint((md - d) / np.asarray(period, np.float64)).astype(np.int64)


def seam_steps(texels: np.ndarray, near: int = 4) -> dict[str, tuple[float, float, float]]:
    """The seam check of a tile's map ``texels`` (H, W[, C]): per axis ("x": columns,
    "y": rows), (mean absolute step across the wrap — last column → first, last row →
    first —, mean absolute step between neighbouring interior columns / rows over the
    whole map, the same over the ``near`` neighbouring pairs on either side of the
    border).  A map that tiles has the first no larger than the others, up to noise: a
    crack that runs along the border raises the step there as it raises the steps of the
    pairs beside it, which is why the near reference is the steadier one."""
    t = np.asarray(texels, np.float64)
    t = t[..., None] if t.ndim == 2 else t
    out = {}
    for name, axis in (("x", 1), ("y", 0)):
        d = np.abs(np.diff(t, axis=axis))
        wrap = np.abs(np.take(t, 0, axis=axis) - np.take(t, -1, axis=axis)).mean()
        n = d.shape[axis]
        k = min(near, n // 2)
        idx = np.r_[0:k, n - k:n]
        out[name] = (float(wrap), float(d.mean()), float(np.take(d, idx, axis=axis).mean()))
    return out
