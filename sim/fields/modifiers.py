"""Fields that modify another field: a per-face mask (§4.2.4) and material noise (§4.2).

* :class:`Masked` multiplies a field by weights in [0, 1] — the image-driven stress of
  Iben & O'Brien 2009, §4.2.4 (Fig. 9): sample a grayscale image at each triangle centre
  (:func:`face_centroid_uv`) and pass ``1 − intensity`` (black = full stress).
* :class:`Noisy` modulates a field by a seeded, spatially correlated random field —
  the "randomness added to the tensor field explicitly" of §4.2 (material
  inhomogeneity, §3.2).
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Callable

import numpy as np

from .base import StressField
from .directional import check_nonnegative

# Rows of centroids evaluated at once by the Fourier noise (bounds the (rows, K) temporary).
NOISE_CHUNK = 8192


def face_centroid_uv(mesh, param_uv) -> np.ndarray:
    """UV coordinates of every face's centroid, through the shared parameterisation.

    Parameters
    ----------
    mesh : CrackMesh — uses ``face_param`` (M,) and ``corner_bary`` (M, 3, 3).
    param_uv : (P, 3, 2) float — UV of each corner of each parameter-mesh face.

    Returns
    -------
    (M, 2) float64 — ``Σ_j b̄_j uv[p, j]`` with ``b̄`` the mean of the face's corner
    barycentric coordinates in its parameter face ``p`` (exact: barycentric maps are
    affine).
    """
    uv = np.asarray(param_uv, dtype=np.float64)
    fp = mesh.face_param
    if uv.ndim != 3 or uv.shape[1:] != (3, 2):
        raise ValueError(f"param_uv: expected shape (P, 3, 2), got {uv.shape}")
    if fp.size and fp.max() >= uv.shape[0]:
        raise ValueError(f"param_uv: expected at least {int(fp.max()) + 1} parameter faces, "
                         f"got {uv.shape[0]}")
    bary = mesh.corner_bary.mean(axis=1)  # (M, 3)
    return np.einsum("mj,mjk->mk", bary, uv[fp])


def _weights(w, n_faces: int) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    if w.shape != (n_faces,):
        raise ValueError(f"Masked.weights: expected {n_faces} values (one per face), got "
                         f"shape {w.shape}")
    if not np.all(np.isfinite(w)) or w.size and (w.min() < 0.0 or w.max() > 1.0):
        raise ValueError("Masked.weights: expected finite values in [0, 1]")
    return w


@dataclass(frozen=True, eq=False)
class Masked(StressField):
    """A field multiplied per face by weights in [0, 1] (§4.2.4, Fig. 9).

    Parameters
    ----------
    field : the wrapped :class:`StressField`.
    weights : (M,) array of values in [0, 1], one per face of the mesh at evaluation
        time, or a callable ``weights(mesh) -> (M,)`` (use a callable when the mesh may
        have been cracked by an earlier pass, since cracking adds faces).  For an image:
        ``lambda m: 1 - sample(image, face_centroid_uv(m, uv))``.

    Both :meth:`initial_stress` and :meth:`stress_rate` are multiplied;
    :meth:`separation_scale` is the wrapped field's, unchanged.
    """

    field: StressField
    weights: np.ndarray | Callable

    def __post_init__(self):
        if not isinstance(self.field, StressField):
            raise ValueError(f"Masked.field: expected a StressField, got {type(self.field)}")
        if not callable(self.weights):
            w = np.asarray(self.weights, dtype=np.float64)
            if w.ndim != 1:
                raise ValueError(f"Masked.weights: expected a 1-D array (one value per face) "
                                 f"or a callable, got shape {w.shape}")
            w = _weights(w, w.shape[0]).copy()
            w.setflags(write=False)
            object.__setattr__(self, "weights", w)

    def face_weights(self, mesh) -> np.ndarray:
        """(M,) weights for ``mesh`` (validated: length and range)."""
        w = self.weights(mesh) if callable(self.weights) else self.weights
        return _weights(w, mesh.n_faces)

    def _masked(self, s, mesh):
        return None if s is None else np.asarray(s, np.float64) * self.face_weights(mesh)[:, None]

    def initial_stress(self, mesh, rng):
        return self._masked(self.field.initial_stress(mesh, rng), mesh)

    def stress_rate(self, mesh, rng):
        return self._masked(self.field.stress_rate(mesh, rng), mesh)

    def separation_scale(self, mesh, rng):
        return self.field.separation_scale(mesh, rng)


@dataclass(frozen=True)
class FourierNoise:
    """Random Fourier features of a Gaussian-correlated scalar field in 3-D.

    ``n(x) = √(2/K) Σ_k cos(ω_k · x + b_k)``, ``ω_k ~ N(0, I/ℓ²)``, ``b_k ~ U(0, 2π)``:
    zero mean, unit variance, and correlation ``E[n(x) n(y)] → exp(−|x − y|² / (2ℓ²))``
    as K grows (Rahimi & Recht 2007).

    Attributes
    ----------
    omega : (F, K, 3) frequencies (1/length) of F independent fields.
    phase : (F, K) phases (radians).
    """

    omega: np.ndarray
    phase: np.ndarray

    @classmethod
    def draw(cls, rng: np.random.Generator, correlation_length: float, n_features: int = 256,
             n_fields: int = 1) -> "FourierNoise":
        """Draw ``n_fields`` independent fields with correlation length ℓ (mesh units)."""
        omega = rng.standard_normal((n_fields, n_features, 3)) / correlation_length
        phase = rng.uniform(0.0, 2.0 * np.pi, (n_fields, n_features))
        return cls(omega, phase)

    def periodic(self, period) -> "FourierNoise":
        """The same fields with x, y frequencies rounded to the lattice ``2π k / L``, so
        they repeat with the period (a tile's noise, :mod:`sim.periodic`); with ℓ ≪ L the
        spectrum barely changes."""
        L = np.asarray(period, dtype=np.float64)
        step = 2.0 * np.pi / L
        omega = self.omega.copy()
        omega[..., :2] = np.round(omega[..., :2] / step) * step
        return FourierNoise(omega, self.phase.copy())

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(F, P) values of the fields at points (P, 3)."""
        pts = np.asarray(points, dtype=np.float64)
        F, K, _ = self.omega.shape
        out = np.empty((F, pts.shape[0]))
        for i in range(F):
            for s in range(0, pts.shape[0], NOISE_CHUNK):
                arg = pts[s:s + NOISE_CHUNK] @ self.omega[i].T + self.phase[i]
                out[i, s:s + NOISE_CHUNK] = np.cos(arg).sum(axis=1)
        return out * np.sqrt(2.0 / K)


def rotate_packed(s: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """``R(θ) σ R(θ)ᵀ`` for packed stresses (M, 3) and angles (M,) in radians."""
    c, t = np.cos(theta), np.sin(theta)
    R = np.stack([np.stack([c, -t], -1), np.stack([t, c], -1)], -2)  # (M, 2, 2)
    S = np.stack([np.stack([s[:, 0], s[:, 2]], -1), np.stack([s[:, 2], s[:, 1]], -1)], -2)
    out = R @ S @ np.swapaxes(R, 1, 2)
    return np.stack([out[:, 0, 0], out[:, 1, 1], 0.5 * (out[:, 0, 1] + out[:, 1, 0])], 1)


@dataclass(frozen=True, eq=False)
class Noisy(StressField):
    """A field modulated by spatially correlated noise: material inhomogeneity (§4.2).

    Two independent unit-variance :class:`FourierNoise` fields ``n1, n2`` with
    correlation length ℓ are evaluated at the face centroids (3-D, so the noise does not
    depend on the parameterisation; on a periodic domain the frequencies are rounded to
    the tile's lattice, :meth:`FourierNoise.periodic`, so the material tiles).  The
    wrapped field's stress is

    * multiplied by ``max(0, 1 + magnitude · n1(c))`` and
    * rotated in each face plane by ``angle_deg · n2(c)`` degrees.

    Determinism and consistency.  The features are drawn from the run's generator on
    the first evaluation for a (mesh, generator) pair and cached (weakly, per mesh), so
    :meth:`initial_stress` and :meth:`stress_rate` of one pass use the same realisation,
    later passes of the same :class:`~sim.simulate.Simulation` keep it (the material does
    not change), and a fresh generator with the same seed reproduces it.  With
    ``magnitude = angle_deg = 0`` nothing is drawn and the wrapped field is returned
    unchanged.  :meth:`separation_scale` is the wrapped field's.

    Parameters
    ----------
    field : the wrapped :class:`StressField`.
    correlation_length : ℓ (mesh units, > 0).
    magnitude : relative strength of the magnitude noise (≥ 0; 0.2 ⇒ ±20 % typical).
    angle_deg : standard deviation of the orientation noise (degrees, ≥ 0).
    n_features : K, Fourier features per field (≥ 1).
    """

    field: StressField
    correlation_length: float
    magnitude: float = 0.2
    angle_deg: float = 0.0
    n_features: int = 256
    _cache: weakref.WeakKeyDictionary = dc_field(default_factory=weakref.WeakKeyDictionary,
                                                 init=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.field, StressField):
            raise ValueError(f"Noisy.field: expected a StressField, got {type(self.field)}")
        if not (np.isfinite(self.correlation_length) and self.correlation_length > 0):
            raise ValueError(f"Noisy.correlation_length: expected a finite length > 0, got "
                             f"{self.correlation_length!r}")
        check_nonnegative("Noisy", magnitude=self.magnitude, angle_deg=self.angle_deg)
        if int(self.n_features) != self.n_features or self.n_features < 1:
            raise ValueError(f"Noisy.n_features: expected an integer ≥ 1, got "
                             f"{self.n_features!r}")

    def noise(self, mesh, rng: np.random.Generator) -> FourierNoise:
        """The realisation for this mesh and generator (drawn once, then cached)."""
        hit = self._cache.get(mesh)
        if hit is not None and hit[0] is rng:
            return hit[1]
        nz = FourierNoise.draw(rng, self.correlation_length, int(self.n_features), 2)
        if getattr(mesh, "period", None) is not None:
            nz = nz.periodic(mesh.period)  # a tile's material repeats with the tile
        self._cache[mesh] = (rng, nz)
        return nz

    def _modulate(self, s, mesh, rng):
        if s is None or (self.magnitude == 0.0 and self.angle_deg == 0.0):
            return s
        n1, n2 = self.noise(mesh, rng)(mesh.centroids())
        s = np.asarray(s, dtype=np.float64) * np.maximum(0.0, 1.0 + self.magnitude * n1)[:, None]
        if self.angle_deg != 0.0:
            s = rotate_packed(s, np.deg2rad(self.angle_deg) * n2)
        return s

    def initial_stress(self, mesh, rng):
        if self.magnitude or self.angle_deg:
            self.noise(mesh, rng)  # draw before the wrapped field uses the generator
        return self._modulate(self.field.initial_stress(mesh, rng), mesh, rng)

    def stress_rate(self, mesh, rng):
        if self.magnitude or self.angle_deg:
            self.noise(mesh, rng)
        return self._modulate(self.field.stress_rate(mesh, rng), mesh, rng)

    def separation_scale(self, mesh, rng):
        return self.field.separation_scale(mesh, rng)
