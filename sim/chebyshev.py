"""Chebyshev (RKC) integration of the relaxation flow: fewer, longer steps (Eqs. 4–9).

Iben & O'Brien 2009, §3.3 and §4.1.  The paper's relaxation is forward Euler on the
gradient flow of the elastic energy, ``dσ/dt = C P g(σ) + r``, ``g = −Cᵀ A σ`` (Eq. 1)
the nodal forces, ``C`` the linearised Green strain of a nodal displacement (Eqs. 8–9),
``P`` the per-node projector (fixed, bonded and mirror nodes) and ``r`` a stress rate
(§4.2); the nodes' virtual displacements follow ``du/dt = P g`` (the substrate anchor
adds ``−k u`` to ``g``).  Forward Euler is stable only for ``Δt ≤ 2 / λ_max`` (see
:mod:`sim.relax`), a bound set by the stiffest element, while the relaxation the
pattern depends on is the slow diffusion of relief over many rings: the loop relaxes
``relax_time_per_event`` per crack, tens of Euler steps per round, and at 300k
triangles those steps are four fifths of the run (docs/simulation.md).

The damped first-order Runge–Kutta–Chebyshev method (Verwer, Hundsdorfer & Sommeijer
1996) integrates the same flow over ``h`` with ``s`` force evaluations, stable for
``h λ_max ≤ β(s)`` (``≈ (2 − 4ε/3) s²`` for small ε) instead of ``2 s``: its stability
polynomial is the shifted Chebyshev polynomial ``R(z) = T_s(ω₀ + ω₁ z) / T_s(ω₀)``, ``ω₀ = 1 + ε/s²``,
``ω₁ = T_s(ω₀) / T_s'(ω₀)``, built by the three-term recurrence

    Y₁ = Y₀ + μ̃₁ h F(Y₀),   Y_j = μ_j Y_{j−1} + ν_j Y_{j−2} + μ̃_j h F(Y_{j−1}),

``μ̃₁ = ω₁/ω₀``, ``μ_j = 2ω₀ b_j/b_{j−1}``, ``ν_j = −b_j/b_{j−2}``, ``μ̃_j = 2ω₁ b_j/b_{j−1}``,
``b_j = 1/T_j(ω₀)``.  ``R(z) = 1 + z + O(z²)`` (first order, like Euler); the slow modes,
``|z| ≪ 1``, follow ``e^z``; every mode in the stable interval decays at least by
``1/T_s(ω₀)`` per step — the damping ``ε`` (:data:`DAMPING`) trades stability range for
that decay.  An interval of ``n`` Euler steps (``n Δt``, ``Δt`` the loop's safe Euler step)
takes about ``√(n)`` evaluations.  Choices the paper leaves open, made here: the
interval and the Euler step are the loop's (the simulated time and the step count it
books are those of Euler, so every stop condition and time-lapse is unchanged);
``λ_max`` is taken as ``2 / Δt`` (the Euler step already carries the loop's safety
margin); intervals where RKC would not save a quarter of the work (:data:`RKC_GAIN`:
up to 11 Euler steps at ε = 8, the loop's usual rounds) stay Euler; at most
:data:`MAX_STAGES` stages per step (the recurrence's rounding stays small).  ε = 8
(:data:`DAMPING`), not the customary small value: measured in docs/simulation.md, weakly
damped steps leave the element-scale stress that a crack insertion creates in place.

A stage is one pass over the nodes and one over the faces, the faces' stress update fused
with the scatter of their new forces (the loop is memory-bound), both on every numba
thread over the mesh's fixed face chunks (:mod:`sim.chunks`: the same sums for any
thread count); intervals that stay Euler run :func:`sim.relax.relax_steps` itself, bit for
bit the ``"euler"`` loop.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from . import chunks as _chunks
from .relax import (chunk_forces, face_strain_rate, gather_forces, relax_steps,
                    scatter_forces)

DAMPING = 8.0  #: ε of the damped RKC polynomial: element-scale modes decay ×0.04 per step
EULER_MAX = 3  #: intervals of at most this many Euler steps are integrated by Euler
MAX_STAGES = 40  #: stages per RKC step at most
#: RKC is used when (stages + 1) per step ≤ this × the Euler steps it replaces: a stage
#: costs ~1.2× an Euler step of the fused kernel, and each step starts with a force pass
RKC_GAIN = 0.75


# ------------------------------------------------------------------ coefficients
def _chebyshev_values(s: int, eps: float):
    """(ω₀, ω₁, T_j(ω₀) for j = 0 … s), ``ω₀ = 1 + ε/s²``, ``ω₁ = T_s(ω₀)/T_s'(ω₀)``."""
    w0 = 1.0 + eps / (s * s)
    t, d1 = np.zeros(s + 1), np.zeros(s + 1)
    t[0] = 1.0
    if s >= 1:
        t[1], d1[1] = w0, 1.0
    for j in range(2, s + 1):
        t[j] = 2.0 * w0 * t[j - 1] - t[j - 2]
        d1[j] = 2.0 * t[j - 1] + 2.0 * w0 * d1[j - 1] - d1[j - 2]
    return w0, t[s] / d1[s], t


def coefficients(s: int, eps: float = DAMPING):
    """Stage coefficients of the ``s``-stage damped RKC step and its stability bound.

    Returns ``(mu, nu, mt, beta)``: arrays indexed by stage 1 … s (entry 0 unused) for
    ``Y_j = μ_j Y_{j−1} + ν_j Y_{j−2} + μ̃_j h F(Y_{j−1})`` (``μ₁ = 1, ν₁ = 0``), and β: the
    step is stable for ``h λ_max ≤ β = (1 + ω₀)/ω₁``.  ``s = 1`` is one Euler step (β = 2).
    """
    mu, nu, mt = np.zeros(s + 1), np.zeros(s + 1), np.zeros(s + 1)
    if s == 1:
        mu[1], mt[1] = 1.0, 1.0
        return mu, nu, mt, 2.0
    w0, w1, t = _chebyshev_values(s, eps)
    b = 1.0 / t
    mu[1], mt[1] = 1.0, w1 * b[1]
    for j in range(2, s + 1):
        mu[j] = 2.0 * w0 * b[j] / b[j - 1]
        nu[j] = -b[j] / b[j - 2]
        mt[j] = 2.0 * w1 * b[j] / b[j - 1]
    return mu, nu, mt, (1.0 + w0) / w1


def stability_bound(s: int, eps: float = DAMPING) -> float:
    """β(s): the ``s``-stage step is stable for ``h λ_max ≤ β``."""
    return coefficients(s, eps)[3]


def plan(n_steps: int, eps: float = DAMPING) -> list[tuple[float, int]]:
    """Split an interval of ``n_steps`` Euler steps into RKC steps.

    Returns ``[(fraction of the interval, stages), …]``: Euler steps ``(1/n, 1)`` unless RKC
    saves a quarter of the work (:data:`RKC_GAIN`), else the fewest RKC steps of at most :data:`MAX_STAGES` stages with
    ``β(s) ≥ 2 n_steps / n_rkc`` (``h λ_max`` in units where the Euler step is 2).
    """
    if n_steps <= 0:
        return []
    if n_steps <= EULER_MAX:
        return [(1.0 / n_steps, 1)] * n_steps
    need = 2.0 * n_steps
    n_rkc = max(1, math.ceil(need / stability_bound(MAX_STAGES, eps)))
    per = need / n_rkc
    s = 2
    while stability_bound(s, eps) < per:
        s += 1
    if n_rkc * (s + 1) > RKC_GAIN * n_steps:  # a stage and a step's start cost more than a step
        return [(1.0 / n_steps, 1)] * n_steps
    return [(1.0 / n_rkc, s)] * n_rkc


# ------------------------------------------------------------------ kernels
@nb.njit(cache=True, fastmath=True, parallel=True)
def rkc_step(faces, W, Y, U, ga, gb, zeroed, proj, use_proj, anchor, rate, use_rate,
             mu, nu, mth, s, M, N, cptr, clo, chi, cmix, n_chunks, shared, start, count, srow,
             slot):
    """One ``s``-stage damped RKC step of the relaxation flow (module notes), in place.

    Y : 3-tuple of (≥M, 3) stress buffers, Y[0] the state on entry; U : 3-tuple of
    (≥N, 3) displacement buffers, U[0] on entry.  ga, gb : (≥N, 3) scratch.  mu, nu, mth :
    (s + 1,) stage coefficients (:func:`coefficients`, ``mth = μ̃ h``).  cptr … srow: the
    face chunks (:attr:`sim.chunks.Chunks.arrays`); slot: (≥ n_pool, 3) scratch.
    Returns the buffer index holding the result.

    A stage is one pass over the nodes (anchor, fixed nodes, projector, displacement)
    and one over the faces — the stress update from the projected forces (Eq. 9) fused
    with the scatter of the new stress's corner forces (Eq. 1) for the next stage, in
    increasing face order within each chunk; chunks and nodes run in parallel, shared
    nodes summed from their slots in face order (:mod:`sim.chunks`).
    """
    ga[:N] = 0.0
    chunk_forces(faces, W, Y[0], ga, cptr, clo, chi, cmix, n_chunks, shared, start, srow, slot)
    prev = 0
    prev2 = 0
    for j in range(1, s + 1):
        out = 1 if j == 1 else 3 - prev - prev2
        u1 = U[prev]
        u2 = U[prev2]
        uo = U[out]
        m_ = mu[j]
        n_ = nu[j]
        h_ = mth[j]
        for n in nb.prange(N):
            gather_forces(shared, start, count, slot, n, ga)
            x = ga[n, 0]
            y = ga[n, 1]
            z = ga[n, 2]
            if anchor > 0.0:
                x -= anchor * u1[n, 0]
                y -= anchor * u1[n, 1]
                z -= anchor * u1[n, 2]
            if zeroed[n]:
                x = 0.0
                y = 0.0
                z = 0.0
            elif use_proj:
                px = proj[n, 0, 0] * x + proj[n, 0, 1] * y + proj[n, 0, 2] * z
                py = proj[n, 1, 0] * x + proj[n, 1, 1] * y + proj[n, 1, 2] * z
                z = proj[n, 2, 0] * x + proj[n, 2, 1] * y + proj[n, 2, 2] * z
                x = px
                y = py
            ga[n, 0] = x
            ga[n, 1] = y
            ga[n, 2] = z
            uo[n, 0] = m_ * u1[n, 0] + n_ * u2[n, 0] + h_ * x
            uo[n, 1] = m_ * u1[n, 1] + n_ * u2[n, 1] + h_ * y
            uo[n, 2] = m_ * u1[n, 2] + n_ * u2[n, 2] + h_ * z
            gb[n, 0] = 0.0
            gb[n, 1] = 0.0
            gb[n, 2] = 0.0
        y1 = Y[prev]
        y2 = Y[prev2]
        yo = Y[out]
        last = j == s
        for c in nb.prange(n_chunks):
            for r in range(cptr[c], cptr[c + 1]):
                mixed = cmix[r]  # the run's faces have a corner at a shared node
                for f in range(clo[r], chi[r]):
                    e0, e1, dsum = face_strain_rate(faces, W, ga, f)
                    e2 = 0.5 * dsum
                    if use_rate:
                        e0 += rate[f, 0]
                        e1 += rate[f, 1]
                        e2 += rate[f, 2]
                    yo[f, 0] = m_ * y1[f, 0] + n_ * y2[f, 0] + h_ * e0
                    yo[f, 1] = m_ * y1[f, 1] + n_ * y2[f, 1] + h_ * e1
                    yo[f, 2] = m_ * y1[f, 2] + n_ * y2[f, 2] + h_ * e2
                    if not last:
                        scatter_forces(faces, W, yo, f, gb, mixed, shared, start, srow, slot)
        ga, gb = gb, ga
        prev2 = prev
        prev = out
    return prev


# ------------------------------------------------------------------ state
def _grow(a: np.ndarray, need: int, fill=0) -> np.ndarray:
    if need <= a.shape[0]:
        return a
    b = np.full((max(need, a.shape[0] + a.shape[0] // 4, 16),) + a.shape[1:], fill, a.dtype)
    b[: a.shape[0]] = a
    return b


class ChebyshevRelaxation:
    """RKC relaxation of one pass on one mesh (module notes): the stage buffers, grown
    with the mesh; the step bound comes from the loop (``Δt``, as for Euler)."""

    def __init__(self, mesh, damping: float = DAMPING):
        if not damping > 0:
            raise ValueError(f"damping: expected ε > 0, got {damping!r}")
        self.mesh = mesh
        self.damping = float(damping)
        N, M = mesh.n_vertices, mesh.n_faces
        self._Y = [np.zeros((M, 3)), np.zeros((M, 3))]  # stage buffers besides the live one
        self._U = [np.zeros((N, 3)), np.zeros((N, 3))]
        self._g = np.zeros((N, 3))
        self._g2 = np.zeros((N, 3))
        self.evaluations = 0  #: force evaluations (stages) so far

    def _fit(self) -> None:
        m = self.mesh
        N, M = m.n_vertices, m.n_faces
        if self._g.shape[0] < N:
            self._g = _grow(self._g, N)
            self._g2 = _grow(self._g2, N)
            self._U = [_grow(u, N) for u in self._U]
        if self._Y[0].shape[0] < M:
            self._Y = [_grow(y, M) for y in self._Y]

    def relax(self, n_steps: int, dt: float, zeroed: np.ndarray, proj, disp: np.ndarray,
              rate: np.ndarray | None, anchor: float, chunks=None) -> int:
        """Integrate ``n_steps · dt`` of the flow in place on ``mesh.stress`` and ``disp``.

        zeroed (≥N,) bool nodes held still; proj (≥N, 3, 3) projectors or None; disp
        (≥N, 3) accumulated virtual displacements; rate (≥M, 3) stress per unit time or
        None; anchor the substrate stiffness k (:func:`sim.relax.relax_steps`); chunks the
        mesh's :class:`sim.chunks.Chunks` (None: one).  Returns the number of force
        evaluations.
        """
        self._fit()
        m = self.mesh
        N, M = m.n_vertices, m.n_faces
        steps = plan(n_steps, self.damping)
        if steps and steps[0][1] == 1:  # Euler is as cheap: the global kernel itself
            relax_steps(m.faces, m.W, m.stress, zeroed, N, dt, n_steps, rate, self._g, disp,
                        proj, anchor, chunks)
            self.evaluations += n_steps
            return n_steps
        T = n_steps * dt
        use_proj = proj is not None
        P = proj if use_proj else np.zeros((1, 3, 3))
        use_rate = rate is not None
        R = rate if use_rate else np.zeros((1, 3))
        Y = (m.stress, self._Y[0], self._Y[1])
        U = (disp, self._U[0], self._U[1])
        if chunks is None:
            chunks = _chunks.single(M, N)
        slot = np.empty((max(chunks.n_pool, 1), 3))
        n_eval = 0
        for frac, s in steps:
            mu, nu, mt, _ = coefficients(s, self.damping)
            out = rkc_step(m.faces, m.W, Y, U, self._g, self._g2, zeroed, P, use_proj, anchor,
                           R, use_rate, mu, nu, mt * (frac * T), s, M, N, *chunks.arrays, slot)
            if out != 0:
                m.stress[:M] = Y[out][:M]
                disp[:N] = U[out][:N]
            n_eval += s
        self.evaluations += n_eval
        return n_eval
