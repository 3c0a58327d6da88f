"""Local relaxation: relax and re-evaluate only where the stress is changing.

Iben & O'Brien 2009, §3.1 and §4.1.  The paper relaxes every element after every crack
(Eqs. 4–9) and re-evaluates every node's separation tensor (Eq. 3).  A crack changes the
stress only near itself, and under a field that is uniform away from cracks and
boundaries the interior is already in equilibrium (zero net nodal force), so the global
loop spends almost all of its time adding zeros.  :class:`LocalRelaxation` does the same
forward-Euler steps on an *active set* of nodes:

* a node moves (``Δp_n = Δt P_n g_n``, Eq. 4) only while its net force exceeds the
  tolerance, ``|P_n g_n| > active_tol · σ_ref · κ_n`` — ``κ_n`` the fan response of
  :mod:`sim.separation` (a length: ``|g_n| / κ_n`` is a stress, independent of element
  size and of the fan's shape) and ``σ_ref`` the field's magnitude, the area-weighted
  RMS of ``|σ|_F`` at the start of the pass (τ when that is zero);
* the candidates of a step are the nodes whose fans' stresses changed in the previous
  step (the halo: every vertex of a face a moving node touched), and the seeds that
  crack insertion adds (every vertex of a face the insertion changed, which includes the
  cracked node, the new tips and every new vertex);
* a node's separation tensor is recomputed only when a face of its fan changed stress
  or geometry since its last evaluation (that part is exact, not an approximation).

A node that falls below the tolerance keeps its small residual force and stops moving
until a change in its fan wakes it; that is the only approximation.  Relief from a crack
spreads about one ring per unit time and its force falls as it spreads (only like 1/√t,
so a relief zone stays above a tolerance ``tol`` for a time ≈ 1/tol²: on fields where
every region keeps relaxing for the whole run, such as the mud setup, the active set
becomes most of the mesh — measured in docs/simulation.md).

A step with more than a third of the nodes as candidates is *dense*: forces scattered
over all faces exactly as :func:`sim.relax.relax_steps` does (same order, same
roundings), then the per-node test and the per-face update in parallel.  A step with
fewer runs on lists, gathering each node's force over its faces in increasing face order
(the global kernel's order; the fastmath roundings agree to ~1 ulp).  With
``active_tol = 0`` every node with any force moves: dense steps equal the global ones
bit for bit, lists steps to rounding, whole runs give the same crack record (tested).

Stress *rates* change the stress everywhere each step; passes with one use the global
kernels (:mod:`sim.simulate`).  The vertex → face table is a padded array of corners
``3 f + i`` (rows in increasing face order, refreshed for the vertices a crack changed);
no per-node-pair structure is kept.

Both cores: the per-node tests and gathers and the per-face stress updates are
independent and run as numba ``prange`` loops (lists steps above :data:`PAR_MIN`
items); each item writes only its own row, so the results are identical for every
thread count.  The force scatter of dense steps and the list building (deduplication of
faces and halo nodes) are sequential.  On a shared machine numba's default threading
layer made two threads slower than one (docs/simulation.md).
"""

from __future__ import annotations

import numpy as np

from . import separation as _sep
from .active_kernels import (DENSE_DIV, PAR_MIN, build_corners, refresh_corners,  # noqa: F401
                             relax_local, separation_local, stiffness_rows, _add_marked)


def _grow(a: np.ndarray, need: int, fill=0) -> np.ndarray:
    if need <= a.shape[0]:
        return a
    b = np.full((max(need, a.shape[0] + a.shape[0] // 4, 16),) + a.shape[1:], fill, dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


def refresh_table(mesh, verts: np.ndarray, adj: np.ndarray, cnt: np.ndarray) -> np.ndarray:
    """Rewrite the corner-table rows of ``verts`` (unique int64) from ``mesh.vf``, widening
    the table when a row does not fit; returns the (possibly new) table."""
    lists = [mesh.vf[v] for v in verts.tolist()]
    ptr = np.zeros(len(lists) + 1, np.int64)
    ptr[1:] = np.cumsum([len(x) for x in lists])
    inc = np.fromiter((f for x in lists for f in x), np.int64, count=int(ptr[-1]))
    while not refresh_corners(mesh.faces, verts, ptr, inc, adj, cnt):
        wider = np.full((adj.shape[0], 2 * adj.shape[1]), -1, np.int32)
        wider[:, : adj.shape[1]] = adj
        adj = wider
    return adj


# ------------------------------------------------------------------ state
class LocalRelaxation:
    """Active-set relaxation and separation of one pass on one mesh (module notes).

    Parameters
    ----------
    mesh : :class:`sim.mesh.CrackMesh` — geometry up to date (``update_geometry``).
    tol : float ≥ 0 — ``SimParams.active_tol``.
    sigma_ref : float > 0 — the field's stress magnitude (see module notes).

    Call :meth:`mesh_changed` with the vertices whose faces changed (after
    ``update_geometry``) before the next :meth:`relax`, :meth:`separation` or
    :meth:`bound`.
    """

    WIDTH = 12  #: initial row width of the corner table (valence; grows when needed)

    def __init__(self, mesh, tol: float, sigma_ref: float):
        if not tol >= 0:
            raise ValueError(f"active_tol: expected ≥ 0, got {tol!r}")
        self.mesh = mesh
        self.tol_abs = float(tol) * float(sigma_ref)
        N, M = mesh.n_vertices, mesh.n_faces
        self._adj, self._cnt = build_corners(mesh.faces, N, self.WIDTH)
        self._cand = np.arange(N, dtype=np.int64)  # every node is a candidate at first
        self._cmark = np.ones(N, bool)
        self._n_cand = N
        self._stale = np.arange(N, dtype=np.int64)
        self._smark = np.ones(N, bool)
        self._n_stale = N
        self._g = np.zeros((N, 3))
        self._keep = np.zeros(N, bool)
        self._flist = np.zeros(M, np.int64)
        self._fmark = np.zeros(M, bool)
        self._zeta = np.zeros((N, 6))
        self._lam = np.zeros(N)
        self._rows = np.zeros(N)
        stiffness_rows(mesh.faces, mesh.W, self._adj, self._cnt, np.arange(N, dtype=np.int64),
                       self._rows)
        self.node_updates = 0  #: Σ candidates over steps (work counters)
        self.face_updates = 0  #: Σ faces relaxed over steps
        self.zeta_updates = 0  #: Σ nodes whose ζ was recomputed

    def _fit(self) -> None:
        m = self.mesh
        N, M = m.n_vertices, m.n_faces
        if self._cmark.shape[0] < N:
            for name in ("_cand", "_stale", "_rows", "_lam"):
                setattr(self, name, _grow(getattr(self, name), N))
            for name in ("_cmark", "_smark", "_keep"):
                setattr(self, name, _grow(getattr(self, name), N, False))
            self._g = _grow(self._g, N)
            self._zeta = _grow(self._zeta, N)
            self._cnt = _grow(self._cnt, N)
            self._adj = _grow(self._adj, N, -1)
        if self._fmark.shape[0] < M:
            self._flist = _grow(self._flist, M)
            self._fmark = _grow(self._fmark, M, False)

    def mesh_changed(self, verts) -> None:
        """Refresh the corner table, the stiffness rows and the seeds for ``verts``."""
        verts = np.unique(np.asarray(verts, dtype=np.int64))
        if verts.size == 0:
            return
        self._fit()
        m = self.mesh
        self._adj = refresh_table(m, verts, self._adj, self._cnt)
        stiffness_rows(m.faces, m.W, self._adj, self._cnt, verts, self._rows)
        self._n_cand = _add_marked(verts, self._cand, self._n_cand, self._cmark)
        self._n_stale = _add_marked(verts, self._stale, self._n_stale, self._smark)

    def invalidate(self) -> None:
        """Mark every node's ζ stale (e.g. for a lower threshold)."""
        self._fit()
        N = self.mesh.n_vertices
        self._stale[:N] = np.arange(N)
        self._smark[:N] = True
        self._n_stale = N

    def relax(self, n_steps: int, dt: float, zeroed: np.ndarray, proj, disp: np.ndarray) -> None:
        """``n_steps`` local steps (:func:`relax_local`); ``proj`` (N, 3, 3) or None."""
        self._fit()
        m = self.mesh
        use_proj = proj is not None
        P = proj if use_proj else np.zeros((1, 3, 3))
        nc, ns, wn, wf, every = relax_local(
            m.faces, m.W, m.stress, zeroed, P, use_proj, m.kappa, self.tol_abs, dt, n_steps,
            self._adj, self._cnt, self._cand, self._n_cand, self._cmark, self._stale,
            self._n_stale, self._smark, self._g, disp, self._keep, self._flist, self._fmark,
            m.n_vertices)
        self._n_cand, self._n_stale = nc, ns
        if every:
            self.invalidate()
        self.node_updates += wn
        self.face_updates += wf

    def separation(self, face_scale, threshold: float) -> tuple[np.ndarray, np.ndarray]:
        """(ζ (N, 6), v⁺ (N,)) views, recomputed where stale (as ``separation_tensors``)."""
        self._fit()
        m = self.mesh
        use_scale = face_scale is not None
        fs = face_scale if use_scale else np.ones(1)
        n = self._n_stale
        N = m.n_vertices
        if n * DENSE_DIV > N:  # most are stale: the global kernel (ζ once per face)
            _sep.separation_tensors(m.faces, m.W, m.stress, N, m.kappa, face_scale,
                                    m.residual, self._zeta, self._lam, threshold)
            self._smark[:N] = False
        else:
            separation_local(m.faces, m.W, m.stress, self._stale, n, self._adj, self._cnt,
                             m.kappa, fs, use_scale, m.residual, self._zeta, self._lam,
                             threshold, self._smark)
        self.zeta_updates += n
        self._n_stale = 0
        return self._zeta[:N], self._lam[:N]

    def bound(self, zeroed: np.ndarray) -> float:
        """Gershgorin bound on λ_max(K), equal to :func:`sim.relax.gershgorin_bound`."""
        rows = self._rows[: self.mesh.n_vertices]
        free = rows[~zeroed]
        return float(free.max()) if free.size else 0.0

    @property
    def n_candidates(self) -> int:
        """Nodes that the next step will test (the current active front)."""
        return self._n_cand
