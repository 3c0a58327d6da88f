"""Small helpers shared by the physics tests (no fixtures, plain functions)."""

from __future__ import annotations

import numpy as np

from sim import CrackMesh


def rotation(rng: np.random.Generator) -> np.ndarray:
    """A random proper rotation matrix (3, 3)."""
    q, r = np.linalg.qr(rng.standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    if np.linalg.det(q) < 0:
        q[:, 0] = -q[:, 0]
    return q


def to_face_frames(mesh: CrackMesh, S: np.ndarray) -> np.ndarray:
    """World-space in-plane tensor S (3×3) → packed stress Eᵀ S E in each face frame."""
    L = np.einsum("fri,rs,fsj->fij", mesh.frames, S, mesh.frames)
    return np.column_stack([L[:, 0, 0], L[:, 1, 1], L[:, 0, 1]])


def unpack2(s: np.ndarray) -> np.ndarray:
    """Packed (…, 3) → full (…, 2, 2) symmetric tensors."""
    out = np.empty(s.shape[:-1] + (2, 2))
    out[..., 0, 0], out[..., 1, 1] = s[..., 0], s[..., 1]
    out[..., 0, 1] = out[..., 1, 0] = s[..., 2]
    return out
