"""Mesh invariants shared by the pipeline tests (plain functions, no fixtures)."""

from __future__ import annotations

import numpy as np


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
