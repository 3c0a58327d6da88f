"""Nodal forces (Eq. 1) and first-order stress relaxation (Eqs. 4–9).

Iben & O'Brien 2009, §3.3 and §4.1.

Stress is stored per element as the symmetric 2×2 tensor in the element's frame, packed
``(σ11, σ22, σ12)``.  With ``G`` and ``F`` from :mod:`sim.geometry`, Eq. 1 reads

    f_i = −A · F σ G_iᵀ                                   (3-vector, world frame)

because ``Σ_j p_j Σ_l β_jl (·)_l = F (·)``.  Relaxation moves every free node virtually
by ``Δp_n = Δt g_n`` (Eq. 4), ``g_n`` the summed force, and adds the resulting change of
the linearised Green strain (Eqs. 5–9, stress = strain with constant 1):

    ∂ε_ij/∂p_[n]r = ½ (F_ri G_nj + G_ni F_rj)                        (Eq. 8, corrected)
    Δσ = Σ_n ∂ε/∂p_n · Δp_n = ½ (Fᵀ D + Dᵀ F),   D = Σ_n Δp_n G_nᵀ      (Eq. 9)

Eq. 8 as printed repeats its first term (``β_mi β_nj`` twice); the derivative of the
symmetric ``ε`` must be symmetric in ``i, j``, which the form above is.

Stability and the step size.  Write ``C`` for the linear map from nodal displacements to
element strains.  Then ``g = −Cᵀ A σ`` and one step is ``σ ← σ − Δt C Cᵀ A σ``, so the
elastic energy ``Σ A |σ|²`` never increases when ``Δt ≤ 2 / λ_max(K)`` with the
stiffness ``K = Cᵀ A C``.  Each entry of ``K`` scales as ``A |G|² ∼ h² / h² = 1``: the
stable step is *independent of element size and of mesh scale*; only element shape
enters (β conditioning bounds it for slivers): on jittered meshes λ_max grows where badly
shaped elements cluster, so Δt of a finer jittered mesh can be ~2× smaller.  :func:`stable_dt` returns a guaranteed
bound from Gershgorin's theorem.

Relaxation time and resolution.  Because the step is dimensionless, one step spreads
stress by about one ring of elements: relief from a free boundary reaches ≈ ``h √(t)``
after a simulated time ``t = steps · Δt`` on a mesh with edge length ``h``.  To reach the
same world distance on a mesh refined by a factor ``k`` in edge length takes ``k²`` times
the steps.  :class:`sim.simulate.SimParams` exposes ``reference_edge_length`` to scale
step counts accordingly (see there).
"""

from __future__ import annotations

import numba as nb
import numpy as np


# W columns (see sim.geometry): G[j, k] at 2j + k, F[r, k] at 6 + 2r + k, area at 12.


@nb.njit(cache=True, fastmath=True, inline="always")
def face_forces(faces, W, stress, f, out):
    """``out[v] −= A F σ_f G_iᵀ`` for the corners (v, i) of face ``f`` (Eq. 1, one face of
    :func:`nodal_forces`)."""
    a = W[f, 12]
    s11 = stress[f, 0]
    s22 = stress[f, 1]
    s12 = stress[f, 2]
    for i in range(3):
        gi0 = W[f, 2 * i]
        gi1 = W[f, 2 * i + 1]
        w0 = s11 * gi0 + s12 * gi1
        w1 = s12 * gi0 + s22 * gi1
        v = faces[f, i]
        out[v, 0] -= a * (W[f, 6] * w0 + W[f, 7] * w1)
        out[v, 1] -= a * (W[f, 8] * w0 + W[f, 9] * w1)
        out[v, 2] -= a * (W[f, 10] * w0 + W[f, 11] * w1)


@nb.njit(cache=True, fastmath=True)
def nodal_forces(faces, W, stress, n_vertices, out):
    """Sum of element forces on every node (Eq. 1): ``f_i = −A F σ G_iᵀ``.

    Parameters
    ----------
    faces : (M, 3) int64
    W : (M, 13) float64 — packed G, F, area (:mod:`sim.geometry`).
    stress : (M, 3) float64 — (σ11, σ22, σ12) in each element's frame.
    n_vertices : int
    out : (≥N, 3) float64 — overwritten with g_n.
    """
    for n in range(n_vertices):
        out[n, 0] = 0.0
        out[n, 1] = 0.0
        out[n, 2] = 0.0
    for f in range(faces.shape[0]):
        face_forces(faces, W, stress, f, out)


@nb.njit(cache=True, fastmath=True, inline="always")
def face_strain_rate(faces, W, g, f):
    """Face ``f``'s strain per unit virtual displacement ``g`` of its nodes: with
    D = Σ_n g_n G_nᵀ (3×2), ``(D₀₀, D₁₁, D₀₁ + D₁₀)`` of Fᵀ D (Eq. 9 with Eq. 8 corrected;
    the shear term is twice the tensor's)."""
    d00 = 0.0
    d01 = 0.0
    d10 = 0.0
    d11 = 0.0
    for i in range(3):
        v = faces[f, i]
        p0 = W[f, 6] * g[v, 0] + W[f, 8] * g[v, 1] + W[f, 10] * g[v, 2]
        p1 = W[f, 7] * g[v, 0] + W[f, 9] * g[v, 1] + W[f, 11] * g[v, 2]
        gi0 = W[f, 2 * i]
        gi1 = W[f, 2 * i + 1]
        d00 += p0 * gi0
        d01 += p0 * gi1
        d10 += p1 * gi0
        d11 += p1 * gi1
    return d00, d11, d01 + d10


@nb.njit(cache=True, fastmath=True)
def face_stress_step(faces, W, stress, g, dt, f):
    """Face ``f``'s stress update from the nodes' virtual displacements, in place:
    Δσ = Δt sym(Fᵀ D) (:func:`face_strain_rate`; Eq. 9 with Eq. 8 corrected).

    faces (M, 3); W (M, 13) packed element data; stress (M, 3) as (σxx, σyy, σxy);
    g (N, 3) the nodes' (projected) forces; dt the step.  Shared by :func:`relax_steps`
    and the active-set kernels (:mod:`sim.active_kernels`), so both round alike."""
    d00, d11, dsum = face_strain_rate(faces, W, g, f)
    stress[f, 0] += dt * d00
    stress[f, 1] += dt * d11
    stress[f, 2] += dt * 0.5 * dsum


@nb.njit(cache=True, inline="always")
def slot_index(shared, start, srow, v, f):
    """Slot of face f's corner at node v, or −1 where v is interior (:mod:`sim.chunks`;
    a shared node's row is short: a linear search; interior nodes, the rule, cost one flag)."""
    if not shared[v]:
        return -1
    k = start[v]
    while srow[k] != f:
        k += 1
    return k


@nb.njit(cache=True, fastmath=True, inline="always")
def face_forces_split(faces, W, stress, f, out, shared, start, srow, slot):
    """:func:`face_forces` for chunked kernels (:mod:`sim.chunks`): a corner whose node
    is shared writes its term ``A F σ G_iᵀ`` into its slot (:func:`sim.chunks.slot_index`)
    instead."""
    a = W[f, 12]
    s11 = stress[f, 0]
    s22 = stress[f, 1]
    s12 = stress[f, 2]
    for i in range(3):
        gi0 = W[f, 2 * i]
        gi1 = W[f, 2 * i + 1]
        w0 = s11 * gi0 + s12 * gi1
        w1 = s12 * gi0 + s22 * gi1
        k = slot_index(shared, start, srow, faces[f, i], f)
        if k >= 0:
            slot[k, 0] = a * (W[f, 6] * w0 + W[f, 7] * w1)
            slot[k, 1] = a * (W[f, 8] * w0 + W[f, 9] * w1)
            slot[k, 2] = a * (W[f, 10] * w0 + W[f, 11] * w1)
        else:
            v = faces[f, i]
            out[v, 0] -= a * (W[f, 6] * w0 + W[f, 7] * w1)
            out[v, 1] -= a * (W[f, 8] * w0 + W[f, 9] * w1)
            out[v, 2] -= a * (W[f, 10] * w0 + W[f, 11] * w1)


@nb.njit(cache=True, fastmath=True, inline="always")
def gather_forces(shared, start, count, slot, n, out):
    """``out[n] = −Σ`` of shared node ``n``'s slots, in increasing face order (the
    one-thread scatter's order; :mod:`sim.chunks`).  Interior nodes are left alone (the
    test reads their one-byte flag, not their row)."""
    if shared[n]:
        x = 0.0
        y = 0.0
        z = 0.0
        for k in range(start[n], start[n] + count[n]):
            x -= slot[k, 0]
            y -= slot[k, 1]
            z -= slot[k, 2]
        out[n, 0] = x
        out[n, 1] = y
        out[n, 2] = z


@nb.njit(cache=True, fastmath=True, inline="always")
def scatter_forces(faces, W, stress, f, out, mixed, shared, start, srow, slot):
    """Face f's corner forces (Eq. 1) on fixed chunks: :func:`face_forces_split` for a
    face of a ``mixed`` run (a corner at a shared node), else :func:`face_forces`."""
    if mixed:
        face_forces_split(faces, W, stress, f, out, shared, start, srow, slot)
    else:
        face_forces(faces, W, stress, f, out)


@nb.njit(cache=True, fastmath=True, parallel=True)
def chunk_forces(faces, W, stress, out, cptr, clo, chi, cmix, n_chunks, shared, start, srow,
                 slot):
    """Eq. 1's scatter on fixed face chunks (:mod:`sim.chunks`): every chunk adds its
    faces' corner forces into ``out`` (zeroed by the caller) at interior nodes and into
    their slots at shared ones (:func:`gather_forces` completes those)."""
    for c in nb.prange(n_chunks):
        for r in range(cptr[c], cptr[c + 1]):
            mixed = cmix[r]
            for f in range(clo[r], chi[r]):
                scatter_forces(faces, W, stress, f, out, mixed, shared, start, srow, slot)


@nb.njit(cache=True, fastmath=True, parallel=True)
def _relax_chunked(faces, W, stress, fixed, N, dt, n_steps, rate, use_rate, g, g2, disp,
                   use_disp, proj, use_proj, anchor, cptr, clo, chi, cmix, n_chunks, shared,
                   start, count, srow, slot):
    """The steps of :func:`relax_steps` on fixed face chunks (:mod:`sim.chunks`);
    returns True when the last forces are in ``g2`` rather than ``g``.

    One pass over the faces per step: each face's stress update (Eq. 9) is followed by
    the scatter of its new stress's forces (Eq. 1) for the next step, in increasing face
    order within its chunk — the sums :func:`nodal_forces` forms — so the faces' data is
    read once per step instead of twice (the loop is memory-bound).  The node pass
    (shared nodes' sums, anchor, fixed nodes, projector, displacement) runs over the
    nodes in parallel.
    """
    cur = g
    nxt = g2
    swapped = False
    cur[:N] = 0.0
    chunk_forces(faces, W, stress, cur, cptr, clo, chi, cmix, n_chunks, shared, start, srow,
                 slot)
    for step in range(n_steps):
        last = step == n_steps - 1
        for n in nb.prange(N):
            gather_forces(shared, start, count, slot, n, cur)
            if use_disp and anchor > 0.0:
                cur[n, 0] -= anchor * disp[n, 0]
                cur[n, 1] -= anchor * disp[n, 1]
                cur[n, 2] -= anchor * disp[n, 2]
            if fixed[n]:
                cur[n, 0] = 0.0
                cur[n, 1] = 0.0
                cur[n, 2] = 0.0
            if use_proj:
                x = cur[n, 0]
                y = cur[n, 1]
                z = cur[n, 2]
                cur[n, 0] = proj[n, 0, 0] * x + proj[n, 0, 1] * y + proj[n, 0, 2] * z
                cur[n, 1] = proj[n, 1, 0] * x + proj[n, 1, 1] * y + proj[n, 1, 2] * z
                cur[n, 2] = proj[n, 2, 0] * x + proj[n, 2, 1] * y + proj[n, 2, 2] * z
            if use_disp:
                disp[n, 0] += dt * cur[n, 0]
                disp[n, 1] += dt * cur[n, 1]
                disp[n, 2] += dt * cur[n, 2]
            if not last:
                nxt[n, 0] = 0.0
                nxt[n, 1] = 0.0
                nxt[n, 2] = 0.0
        for c in nb.prange(n_chunks):
            # runs of faces with every corner at an interior node scatter plainly, runs
            # with a shared corner write slots (the branch stays out of the face loops)
            for r in range(cptr[c], cptr[c + 1]):
                mixed = cmix[r]
                for f in range(clo[r], chi[r]):
                    face_stress_step(faces, W, stress, cur, dt, f)
                    if use_rate:
                        stress[f, 0] += dt * rate[f, 0]
                        stress[f, 1] += dt * rate[f, 1]
                        stress[f, 2] += dt * rate[f, 2]
                    if not last:
                        scatter_forces(faces, W, stress, f, nxt, mixed, shared, start, srow,
                                       slot)
        if not last:
            cur, nxt = nxt, cur
            swapped = not swapped
    return swapped


@nb.njit(cache=True, fastmath=True)
def _relax_plain(faces, W, stress, fixed, n_vertices, dt, n_steps, rate, g, disp, proj,
                 anchor):
    """:func:`relax_steps` on one thread with the plain scatter (one chunk)."""
    M = faces.shape[0]
    N = n_vertices
    nfix = 0
    for n in range(N):
        if fixed[n]:
            nfix += 1
    fix_idx = np.empty(nfix, np.int64)
    k = 0
    for n in range(N):
        if fixed[n]:
            fix_idx[k] = n
            k += 1
    # One pass over the faces per step: each face's stress update (Eq. 9) is followed by
    # the scatter of its new stress's forces (Eq. 1) for the next step, in increasing face
    # order — the sums nodal_forces would form, so the results do not change; the faces'
    # data is read once per step instead of twice (the loop is memory-bound).
    g2 = np.empty((N, 3))
    cur = g
    nxt = g2
    if n_steps > 0:
        nodal_forces(faces, W, stress, N, cur)
    for step in range(n_steps):
        if disp is not None:  # (a None disp must stay pruned for numba's typing)
            if anchor > 0.0:
                for n in range(N):
                    cur[n, 0] -= anchor * disp[n, 0]
                    cur[n, 1] -= anchor * disp[n, 1]
                    cur[n, 2] -= anchor * disp[n, 2]
        for k in range(nfix):
            cur[fix_idx[k], 0] = 0.0
            cur[fix_idx[k], 1] = 0.0
            cur[fix_idx[k], 2] = 0.0
        if proj is not None:
            for n in range(N):
                x = cur[n, 0]
                y = cur[n, 1]
                z = cur[n, 2]
                cur[n, 0] = proj[n, 0, 0] * x + proj[n, 0, 1] * y + proj[n, 0, 2] * z
                cur[n, 1] = proj[n, 1, 0] * x + proj[n, 1, 1] * y + proj[n, 1, 2] * z
                cur[n, 2] = proj[n, 2, 0] * x + proj[n, 2, 1] * y + proj[n, 2, 2] * z
        if disp is not None:
            for n in range(N):
                disp[n, 0] += dt * cur[n, 0]
                disp[n, 1] += dt * cur[n, 1]
                disp[n, 2] += dt * cur[n, 2]
        last = step == n_steps - 1
        if not last:
            for n in range(N):
                nxt[n, 0] = 0.0
                nxt[n, 1] = 0.0
                nxt[n, 2] = 0.0
        for f in range(M):
            face_stress_step(faces, W, stress, cur, dt, f)
            if rate is not None:
                stress[f, 0] += dt * rate[f, 0]
                stress[f, 1] += dt * rate[f, 1]
                stress[f, 2] += dt * rate[f, 2]
            if not last:
                face_forces(faces, W, stress, f, nxt)
        if not last:
            cur, nxt = nxt, cur
    if n_steps > 0 and cur is not g:  # g holds the last step's forces (the contract)
        g[:N] = cur[:N]


_NONE3 = np.zeros((1, 3))
_NONE33 = np.zeros((1, 3, 3))


def relax_steps(faces, W, stress, fixed, n_vertices, dt, n_steps, rate, g, disp, proj=None,
                anchor=0.0, chunks=None):
    """Run ``n_steps`` forward-Euler relaxation steps in place (Eqs. 4–9).

    Parameters
    ----------
    faces : (M, 3) int64; W : (M, 13) packed element data.
    stress : (M, 3) float64 — updated in place.
    fixed : (≥N,) bool — fixed-boundary vertices get zero net force (§4.1).
    dt : float — step Δt (dimensionless, see module notes).
    n_steps : int
    rate : (M, 3) float64 or None — stress added per unit simulated time, i.e.
        ``rate · dt`` per step (e.g. per-step shrinkage cδ, §4.2).
    g : (≥N, 3) float64 — scratch; holds the net forces of the last step on return.
    disp : (≥N, 3) float64 or None — accumulates ``Σ Δt g`` per node (for Eq. 15).
    proj : (≥N, 3, 3) float64 or None — per-node projector applied to the net force
        before it moves the node (``g_n ← P_n g_n``): identity for a free node, the
        tangent-plane projector for a layer bonded to its substrate (see
        :class:`sim.constraints.Projectors`).  None: every node free (the paper).
    anchor : float ≥ 0 — the substrate's shear stiffness k of a bonded layer: each node is
        pulled back towards where it was bonded, ``g_n ← P_n (g_n − k u_n)`` with ``u_n``
        the accumulated displacement ``disp`` (no effect without it).  0: no substrate
        (the paper).  See :class:`sim.simulate.SimParams` ``bond_length``.
    chunks : :class:`sim.chunks.Chunks` of this mesh state, or None (one chunk: the
        plain scatter on one thread).  With several chunks the steps run on every numba
        thread, with the same results for any thread count.
    """
    N = int(n_vertices)
    if n_steps <= 0:
        return
    if chunks is None or chunks.n_chunks == 1:
        _relax_plain(faces, W, stress, fixed, N, dt, n_steps, rate, g, disp, proj, anchor)
        return
    g2 = np.empty((N, 3))
    if _relax_chunked(faces, W, stress, fixed, N, dt, int(n_steps),
                      _NONE3 if rate is None else rate, rate is not None, g, g2,
                      _NONE3 if disp is None else disp, disp is not None,
                      _NONE33 if proj is None else proj, proj is not None, float(anchor),
                      *chunks.arrays,
                      np.empty((max(chunks.n_pool, 1), 3))):
        g[:N] = g2[:N]


@nb.njit(cache=True, inline="always")
def stiffness_terms(W, f):
    """Face ``f``'s terms of its three corners' Gershgorin rows:
    ``A ‖F‖² ‖G_i‖ Σ_m ‖G_m‖`` (:func:`stiffness_bound`)."""
    fn2 = 0.0  # ‖F‖₂² ≤ ‖F‖_F² (cheap, still an upper bound)
    for c in range(6, 12):
        fn2 += W[f, c] ** 2
    g0 = np.sqrt(W[f, 0] ** 2 + W[f, 1] ** 2)
    g1 = np.sqrt(W[f, 2] ** 2 + W[f, 3] ** 2)
    g2 = np.sqrt(W[f, 4] ** 2 + W[f, 5] ** 2)
    c = W[f, 12] * fn2 * (g0 + g1 + g2)
    return c * g0, c * g1, c * g2


@nb.njit(cache=True)
def stiffness_bound(faces, W, fixed, n_vertices, scratch):
    """Gershgorin upper bound on ``λ_max(K)``, ``K = Cᵀ A C`` (see module notes).

    Row ``n`` of ``K`` is bounded by ``Σ_f A_f ‖F_f‖² ‖G_fn‖ Σ_m ‖G_fm‖`` (operator
    norms: ‖C_fn‖ ≤ ‖F_f‖₂ ‖G_fn‖).  Fixed vertices are excluded (their rows are zero).
    """
    for n in range(n_vertices):
        scratch[n] = 0.0
    for f in range(faces.shape[0]):
        r0, r1, r2 = stiffness_terms(W, f)
        scratch[faces[f, 0]] += r0
        scratch[faces[f, 1]] += r1
        scratch[faces[f, 2]] += r2
    best = 0.0
    for n in range(n_vertices):
        if not fixed[n] and scratch[n] > best:
            best = scratch[n]
    return best


@nb.njit(cache=True)
def stiffness_apply(faces, W, fixed, n_vertices, u, out):
    """``out = K u`` with ``K = Cᵀ A C`` (fixed vertices' rows and columns removed)."""
    for n in range(n_vertices):
        out[n, 0] = 0.0
        out[n, 1] = 0.0
        out[n, 2] = 0.0
    for f in range(faces.shape[0]):
        d00 = 0.0
        d01 = 0.0
        d10 = 0.0
        d11 = 0.0
        for i in range(3):
            v = faces[f, i]
            if fixed[v]:
                continue
            p0 = W[f, 6] * u[v, 0] + W[f, 8] * u[v, 1] + W[f, 10] * u[v, 2]
            p1 = W[f, 7] * u[v, 0] + W[f, 9] * u[v, 1] + W[f, 11] * u[v, 2]
            d00 += p0 * W[f, 2 * i]
            d01 += p0 * W[f, 2 * i + 1]
            d10 += p1 * W[f, 2 * i]
            d11 += p1 * W[f, 2 * i + 1]
        e12 = 0.5 * (d01 + d10)
        a = W[f, 12]
        for i in range(3):
            v = faces[f, i]
            if fixed[v]:
                continue
            w0 = d00 * W[f, 2 * i] + e12 * W[f, 2 * i + 1]
            w1 = e12 * W[f, 2 * i] + d11 * W[f, 2 * i + 1]
            out[v, 0] += a * (W[f, 6] * w0 + W[f, 7] * w1)
            out[v, 1] += a * (W[f, 8] * w0 + W[f, 9] * w1)
            out[v, 2] += a * (W[f, 10] * w0 + W[f, 11] * w1)


def gershgorin_bound(faces, W, fixed, n_vertices: int) -> float:
    """Cheap guaranteed upper bound on λ_max(K) (see :func:`stiffness_bound`)."""
    return stiffness_bound(faces, W, fixed, n_vertices, np.empty(n_vertices))


def max_stiffness_eigenvalue(faces, W, fixed, n_vertices: int, iterations: int = 40) -> float:
    """Estimate ``λ_max(K)`` by power iteration from a fixed start (deterministic).

    The Rayleigh quotient approaches λ_max from below; :func:`stable_dt` adds a margin
    and caps the result by the Gershgorin bound, which is guaranteed but about 3× loose
    on typical meshes.
    """
    u = np.sin(np.arange(3 * n_vertices, dtype=np.float64) * 0.7071 + 0.3).reshape(-1, 3)
    out = np.empty_like(u)
    lam = 0.0
    for _ in range(iterations):
        stiffness_apply(faces, W, fixed, n_vertices, u, out)
        nu = float(np.sum(u * u))
        no = float(np.sqrt(np.sum(out * out)))
        if nu == 0.0 or no == 0.0:
            break
        lam = float(np.sum(out * u)) / nu
        u, out = out / no, u
    return lam


POWER_MARGIN = 1.1  #: power iteration underestimates λ_max: take this margin on top


def stable_dt(faces, W, fixed, n_vertices: int, safety: float = 0.5) -> float:
    """Step size ``Δt = safety · 2 / λ_max(K)`` (λ_max estimated with a 10 % margin).

    ``safety ≤ 1`` keeps the energy decreasing (Δt λ_max ≤ 2); 0.5, the default, also
    keeps every mode free of oscillation (Δt λ ≤ 1).
    """
    lam = POWER_MARGIN * max_stiffness_eigenvalue(faces, W, fixed, n_vertices)
    lam = min(lam, gershgorin_bound(faces, W, fixed, n_vertices))
    if lam <= 0.0:
        return 1.0
    return safety * 2.0 / lam


def elastic_energy(stress: np.ndarray, area: np.ndarray) -> float:
    """``Σ_f A_f |σ_f|²_F`` for packed stresses (M, 3)."""
    s = stress
    return float(np.sum(area * (s[:, 0] ** 2 + s[:, 1] ** 2 + 2.0 * s[:, 2] ** 2)))
