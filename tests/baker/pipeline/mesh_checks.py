"""Mesh invariants shared by the pipeline tests (plain functions, no fixtures)."""

from __future__ import annotations

import numpy as np

from baker.pipeline.unwrap import uv_overlaps


def edge_use(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (E, 2) and how many faces use each."""
    e = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(e, axis=0, return_counts=True)


def is_watertight_oriented(faces: np.ndarray) -> bool:
    """Every edge in exactly two faces, traversed in opposite directions."""
    he = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    _, counts = edge_use(faces)
    return bool(np.all(counts == 2) and np.unique(he, axis=0).shape[0] == he.shape[0])


def min_angles(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M,) smallest interior angle of each triangle, degrees."""
    t = pos[faces]
    out = []
    for i in range(3):
        u = t[:, (i + 1) % 3] - t[:, i]
        v = t[:, (i + 2) % 3] - t[:, i]
        c = (u * v).sum(1) / (np.linalg.norm(u, axis=1) * np.linalg.norm(v, axis=1))
        out.append(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))
    return np.min(out, axis=0)


def edge_lengths(pos: np.ndarray, faces: np.ndarray) -> np.ndarray:
    return np.linalg.norm(pos[faces] - pos[faces[:, [1, 2, 0]]], axis=2).ravel()


def total_area(pos: np.ndarray, faces: np.ndarray) -> float:
    p = pos[faces]
    return float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())


def raster_charts(atlas) -> np.ndarray:
    """(R, R) chart id of the face whose UV triangle strictly contains each texel centre,
    −1 for empty; asserts that no texel centre lies inside two triangles (overlap)."""
    R = atlas.resolution
    img = -np.ones((R, R), np.int64)
    tri = atlas.uv[atlas.faces] * R  # texel coordinates (x = column, y = row)
    for f in range(tri.shape[0]):
        t = tri[f]
        x0, y0 = np.floor(t.min(axis=0) - 0.5).astype(int)
        x1, y1 = np.ceil(t.max(axis=0) + 0.5).astype(int)
        xs, ys = np.meshgrid(np.arange(max(x0, 0), min(x1, R)) + 0.5,
                             np.arange(max(y0, 0), min(y1, R)) + 0.5)
        pts = np.stack([xs.ravel(), ys.ravel()], axis=1)
        area2 = (t[1, 0] - t[0, 0]) * (t[2, 1] - t[0, 1]) \
            - (t[1, 1] - t[0, 1]) * (t[2, 0] - t[0, 0])
        inside = np.ones(pts.shape[0], bool)
        for k in range(3):
            a, b = t[k], t[(k + 1) % 3]
            ef = (b[0] - a[0]) * (pts[:, 1] - a[1]) - (b[1] - a[1]) * (pts[:, 0] - a[0])
            ef = ef * np.sign(area2)
            inside &= ef > 1e-9 * abs(area2)
        px = (pts[inside] - 0.5).astype(int)
        prev = img[px[:, 1], px[:, 0]]
        assert np.all(prev < 0), f"face {f}'s UV triangle overlaps another face"
        img[px[:, 1], px[:, 0]] = atlas.face_chart[f]
    return img


def check_atlas(atlas, positions: np.ndarray, faces: np.ndarray) -> None:
    """uv in [0, 1], faces preserved, UV triangles non-degenerate, charts disjoint and
    separated by ≥ padding − 1 texels."""
    from scipy.spatial import cKDTree

    assert atlas.uv.dtype == np.float64 and atlas.uv.shape == (atlas.vmapping.size, 2)
    assert atlas.uv.min() >= 0.0 and atlas.uv.max() <= 1.0
    np.testing.assert_array_equal(atlas.vmapping[atlas.faces], faces)
    t = atlas.uv[atlas.faces] * atlas.resolution
    a2 = (t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1]) \
        - (t[:, 1, 1] - t[:, 0, 1]) * (t[:, 2, 0] - t[:, 0, 0])
    assert np.abs(a2).min() > 1e-6, "a face has a degenerate UV triangle"
    assert atlas.charts == atlas.face_chart.max() + 1 and 0 < atlas.utilization <= 1
    assert atlas.overlapping_faces == 0
    assert not uv_overlaps(atlas.uv, atlas.faces, atlas.resolution).any()
    img = raster_charts(atlas)
    ys, xs = np.nonzero(img >= 0)
    lab = img[ys, xs]
    pts = np.stack([xs, ys], axis=1).astype(float)
    assert set(np.unique(lab)) == set(range(atlas.charts)), "a chart covers no texel centre"
    for c in range(atlas.charts):
        other = cKDTree(pts[lab != c])
        d, _ = other.query(pts[lab == c])
        assert d.min() >= atlas.padding_px - 1, \
            f"chart {c} is {d.min():.2f} texels from another (padding {atlas.padding_px})"
