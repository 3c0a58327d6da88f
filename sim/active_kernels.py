"""Numba kernels of the local relaxation (:mod:`sim.active`): corner table, active
steps (Eqs. 4–9), per-node separation tensors (Eq. 3) and stiffness rows.

Iben & O'Brien 2009, §3.3–§4.1.  See :mod:`sim.active` for the method.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .geometry import _sym2_eig
from .relax import face_forces, face_stress_step, stiffness_terms
from .separation import _add_m, sym3_max_eigenvalue

DENSE_DIV = 3  #: a step with more than N / DENSE_DIV candidates tests every node
PAR_MIN = 4096  #: below this many nodes or faces a loop runs on one thread (start-up cost)
# The global kernels' fastmath (sim.relax): the dense path's scatter then rounds exactly
# as relax.relax_steps does; the gathered sums of the lists path agree to rounding.
_FM = True


# ------------------------------------------------------------------ adjacency
@nb.njit(cache=True)
def build_corners(faces, n_vertices, width):
    """Padded vertex → corner table: row v lists ``3 f + i`` for every face f with
    ``faces[f, i] == v``, in increasing f.  Returns (table (N, K) int32, counts (N,))."""
    cnt = np.zeros(n_vertices, np.int64)
    for f in range(faces.shape[0]):
        for i in range(3):
            cnt[faces[f, i]] += 1
    K = width
    for v in range(n_vertices):
        if cnt[v] > K:
            K = cnt[v]
    adj = np.full((n_vertices, K), -1, np.int32)
    cnt[:] = 0
    for f in range(faces.shape[0]):
        for i in range(3):
            v = faces[f, i]
            adj[v, cnt[v]] = 3 * f + i
            cnt[v] += 1
    return adj, cnt


@nb.njit(cache=True)
def refresh_corners(faces, verts, ptr, inc, adj, cnt):
    """Rewrite rows ``verts`` from CSR incident-face lists (``inc[ptr[k]:ptr[k+1]]``,
    any order).  Returns False (and writes nothing more) if a row would not fit."""
    for k in range(verts.shape[0]):
        if ptr[k + 1] - ptr[k] > adj.shape[1]:
            return False
    for k in range(verts.shape[0]):
        v = verts[k]
        row = np.sort(inc[ptr[k]:ptr[k + 1]])
        for j in range(row.shape[0]):
            f = row[j]
            i = 0
            while faces[f, i] != v:
                i += 1
            adj[v, j] = 3 * f + i
        for j in range(row.shape[0], adj.shape[1]):
            adj[v, j] = -1
        cnt[v] = row.shape[0]
    return True


# ------------------------------------------------------------------ kernels
@nb.njit(cache=True, fastmath=_FM)
def _node_force(faces, W, stress, adj, cnt, v):
    """Net force on v (Eq. 1) gathered over its faces in increasing face order."""
    x = 0.0
    y = 0.0
    z = 0.0
    for j in range(cnt[v]):
        e = adj[v, j]
        f = e // 3
        i = e - 3 * f
        a = W[f, 12]
        s11 = stress[f, 0]
        s22 = stress[f, 1]
        s12 = stress[f, 2]
        gi0 = W[f, 2 * i]
        gi1 = W[f, 2 * i + 1]
        w0 = s11 * gi0 + s12 * gi1
        w1 = s12 * gi0 + s22 * gi1
        x -= a * (W[f, 6] * w0 + W[f, 7] * w1)
        y -= a * (W[f, 8] * w0 + W[f, 9] * w1)
        z -= a * (W[f, 10] * w0 + W[f, 11] * w1)
    return x, y, z


@nb.njit(cache=True, fastmath=_FM)
def _test(zeroed, proj, use_proj, kappa, tol_abs, v, g):
    """g[v] ← P_v g[v] (0 if fixed); True if it exceeds the node's tolerance."""
    x = g[v, 0]
    y = g[v, 1]
    z = g[v, 2]
    if zeroed[v]:
        x = 0.0
        y = 0.0
        z = 0.0
    if use_proj:
        px = proj[v, 0, 0] * x + proj[v, 0, 1] * y + proj[v, 0, 2] * z
        py = proj[v, 1, 0] * x + proj[v, 1, 1] * y + proj[v, 1, 2] * z
        pz = proj[v, 2, 0] * x + proj[v, 2, 1] * y + proj[v, 2, 2] * z
        x = px
        y = py
        z = pz
    g[v, 0] = x
    g[v, 1] = y
    g[v, 2] = z
    lim = tol_abs * kappa[v]
    return x * x + y * y + z * z > lim * lim


@nb.njit(cache=True, fastmath=_FM)
def _force_and_test(faces, W, stress, adj, cnt, zeroed, proj, use_proj, kappa, tol_abs, v, g):
    """g[v] ← P_v g_v gathered (Eq. 1); True if it exceeds the node's tolerance."""
    x, y, z = _node_force(faces, W, stress, adj, cnt, v)
    g[v, 0] = x
    g[v, 1] = y
    g[v, 2] = z
    return _test(zeroed, proj, use_proj, kappa, tol_abs, v, g)


@nb.njit(cache=True, parallel=True, fastmath=_FM)
def relax_local(faces, W, stress, zeroed, proj, use_proj, kappa, tol_abs, dt, n_steps,
                adj, cnt, cand, n_cand, cmark, stale, n_stale, smark, g, disp,
                keep, flist, fmark, n_vertices):
    """``n_steps`` forward-Euler steps (Eqs. 4–9) on the active set, in place.

    Parameters
    ----------
    faces (M, 3), W (M, 13), stress (M, 3) — as :func:`sim.relax.relax_steps`.
    zeroed (≥N,) bool — nodes whose force is zeroed (fixed, §4.1).
    proj (≥N, 3, 3), use_proj — per-node projectors (:mod:`sim.constraints`).
    kappa (≥N,) — fan responses (length); ``tol_abs`` = active_tol · σ_ref (stress).
    adj, cnt — corner table (:func:`build_corners`).
    cand[:n_cand], cmark — the candidates (nodes whose fans changed), marked in cmark;
        on return the candidates of the next step.
    stale[:n_stale], smark — nodes whose ζ is stale; nodes of changed fans are appended.
    g (≥N, 3) — zero except at the nodes that moved in the last step (kept so).
    disp (≥N, 3) — accumulates Σ Δt P g (Eq. 15).
    keep, flist, fmark — scratch (≥N, ≥M, ≥M; fmark all False between calls).
    n_vertices — N.  A step with more than N / DENSE_DIV candidates tests every node
    without lists (the global kernel's work, in parallel); then every ζ is stale.

    Returns (n_cand, n_stale, node updates, face updates, every ζ stale).
    """
    N = n_vertices
    M = faces.shape[0]
    work_n = 0
    work_f = 0
    all_stale = False
    for _ in range(n_steps):
        if n_cand == 0:
            break
        if n_cand * DENSE_DIV > N:
            # dense step: every node is tested (the global kernel's scatter, in face
            # order: the same sums)
            for v in range(N):
                g[v, 0] = 0.0
                g[v, 1] = 0.0
                g[v, 2] = 0.0
            for f in range(M):
                face_forces(faces, W, stress, f, g)
            for v in nb.prange(N):
                kv = _test(zeroed, proj, use_proj, kappa, tol_abs, v, g)
                keep[v] = kv
                if kv:
                    disp[v, 0] += dt * g[v, 0]
                    disp[v, 1] += dt * g[v, 1]
                    disp[v, 2] += dt * g[v, 2]
                else:
                    g[v, 0] = 0.0
                    g[v, 1] = 0.0
                    g[v, 2] = 0.0
            for f in nb.prange(M):
                ch = keep[faces[f, 0]] or keep[faces[f, 1]] or keep[faces[f, 2]]
                fmark[f] = ch
                if ch:
                    face_stress_step(faces, W, stress, g, dt, f)
            work_n += N
            work_f += M
            all_stale = True
            n_mov = 0
            for v in range(N):
                if keep[v]:
                    n_mov += 1
            n_cand = 0
            if n_mov * DENSE_DIV > N:  # stay dense: everybody is a candidate
                for v in range(N):
                    cand[v] = v
                    cmark[v] = True
                n_cand = N
            else:  # back to lists: the vertices of the changed faces
                for v in range(N):
                    cmark[v] = False
                for f in range(M):
                    if fmark[f]:
                        fmark[f] = False
                        for i in range(3):
                            v = faces[f, i]
                            if not cmark[v]:
                                cmark[v] = True
                                cand[n_cand] = v
                                n_cand += 1
            continue
        # forces on the candidates; nobody else's fan changed since its force fell below
        # the tolerance (or was zero)
        if n_cand > PAR_MIN:
            for k in nb.prange(n_cand):
                keep[k] = _force_and_test(faces, W, stress, adj, cnt, zeroed, proj, use_proj,
                                          kappa, tol_abs, cand[k], g)
        else:
            for k in range(n_cand):
                keep[k] = _force_and_test(faces, W, stress, adj, cnt, zeroed, proj, use_proj,
                                          kappa, tol_abs, cand[k], g)
        work_n += n_cand
        n_f = 0
        for k in range(n_cand):
            v = cand[k]
            cmark[v] = False
            if keep[k]:
                disp[v, 0] += dt * g[v, 0]
                disp[v, 1] += dt * g[v, 1]
                disp[v, 2] += dt * g[v, 2]
                for j in range(cnt[v]):
                    f = adj[v, j] // 3
                    if not fmark[f]:
                        fmark[f] = True
                        flist[n_f] = f
                        n_f += 1
            else:
                g[v, 0] = 0.0
                g[v, 1] = 0.0
                g[v, 2] = 0.0
        if n_f > PAR_MIN:
            for k in nb.prange(n_f):
                face_stress_step(faces, W, stress, g, dt, flist[k])
        else:
            for k in range(n_f):
                face_stress_step(faces, W, stress, g, dt, flist[k])
        work_f += n_f
        # the halo: every vertex of a changed face is a candidate of the next step
        n_cand = 0
        for k in range(n_f):
            f = flist[k]
            fmark[f] = False
            for i in range(3):
                v = faces[f, i]
                if not cmark[v]:
                    cmark[v] = True
                    cand[n_cand] = v
                    n_cand += 1
                if not all_stale and not smark[v]:
                    smark[v] = True
                    stale[n_stale] = v
                    n_stale += 1
    return n_cand, n_stale, work_n, work_f, all_stale


@nb.njit(cache=True, fastmath=_FM)
def _node_zeta(faces, W, stress, adj, cnt, v, kappa, face_scale, use_scale, residual, zeta,
               lam, threshold):
    """ζ of node v (Eq. 3, normalised) as :func:`sim.separation.separation_tensors`
    computes it, with the sums gathered over v's faces in increasing face order."""
    sp0 = 0.0
    sp1 = 0.0
    sp2 = 0.0
    sm0 = 0.0
    sm1 = 0.0
    sm2 = 0.0
    m0 = 0.0
    m1 = 0.0
    m2 = 0.0
    m3 = 0.0
    m4 = 0.0
    m5 = 0.0
    wsum = 0.0
    asum = 0.0
    for j in range(cnt[v]):
        e = adj[v, j]
        f = e // 3
        i = e - 3 * f
        a = W[f, 12]
        if use_scale:
            wsum += a * face_scale[f]
            asum += a
        l1, l2, c, s = _sym2_eig(stress[f, 0], stress[f, 1], stress[f, 2])
        p1 = max(l1, 0.0)
        p2 = max(l2, 0.0)
        n1 = min(l1, 0.0)
        n2 = min(l2, 0.0)
        for part in range(2):
            if part == 0:
                if not p1 > 0.0:
                    continue
                t11 = p1 * c * c + p2 * s * s
                t22 = p1 * s * s + p2 * c * c
                t12 = (p1 - p2) * c * s
                sign = 1.0
            else:
                if not n2 < 0.0:
                    continue
                t11 = n1 * c * c + n2 * s * s
                t22 = n1 * s * s + n2 * c * c
                t12 = (n1 - n2) * c * s
                sign = -1.0
            gi0 = W[f, 2 * i]
            gi1 = W[f, 2 * i + 1]
            w0 = t11 * gi0 + t12 * gi1
            w1 = t12 * gi0 + t22 * gi1
            x = -a * (W[f, 6] * w0 + W[f, 7] * w1)
            y = -a * (W[f, 8] * w0 + W[f, 9] * w1)
            z = -a * (W[f, 10] * w0 + W[f, 11] * w1)
            if part == 0:
                sp0 += x
                sp1 += y
                sp2 += z
            else:
                sm0 += x
                sm1 += y
                sm2 += z
            n = np.sqrt(x * x + y * y + z * z)
            if n != 0.0:
                inv = sign / n
                m0 += x * x * inv
                m1 += y * y * inv
                m2 += z * z * inv
                m3 += x * y * inv
                m4 += y * z * inv
                m5 += x * z * inv
    for k in range(6):
        zeta[v, k] = 0.0
    for part in range(2):
        x, y, z, sign = (sp0, sp1, sp2, -1.0) if part == 0 else (sm0, sm1, sm2, 1.0)
        _add_m(zeta, v, x, y, z, sign)
    inv = 0.0 if kappa[v] <= 0.0 else 0.5 / kappa[v]
    if use_scale and asum > 0.0:
        inv *= wsum / asum
    zeta[v, 0] = (zeta[v, 0] + m0) * inv + residual[v, 0]
    zeta[v, 1] = (zeta[v, 1] + m1) * inv + residual[v, 1]
    zeta[v, 2] = (zeta[v, 2] + m2) * inv + residual[v, 2]
    zeta[v, 3] = (zeta[v, 3] + m3) * inv + residual[v, 3]
    zeta[v, 4] = (zeta[v, 4] + m4) * inv + residual[v, 4]
    zeta[v, 5] = (zeta[v, 5] + m5) * inv + residual[v, 5]
    z = zeta[v]
    bound = max(z[0] + abs(z[3]) + abs(z[5]),
                max(z[1] + abs(z[3]) + abs(z[4]), z[2] + abs(z[4]) + abs(z[5])))
    lam[v] = sym3_max_eigenvalue(z) if bound > threshold else bound


@nb.njit(cache=True, parallel=True)
def separation_local(faces, W, stress, verts, n, adj, cnt, kappa, face_scale, use_scale,
                     residual, zeta, lam, threshold, smark):
    """ζ and v⁺ (:func:`_node_zeta`) of ``verts[:n]``; clears their stale marks."""
    if n > PAR_MIN:
        for k in nb.prange(n):
            _node_zeta(faces, W, stress, adj, cnt, verts[k], kappa, face_scale, use_scale,
                       residual, zeta, lam, threshold)
    else:
        for k in range(n):
            _node_zeta(faces, W, stress, adj, cnt, verts[k], kappa, face_scale, use_scale,
                       residual, zeta, lam, threshold)
    for k in range(n):
        smark[verts[k]] = False


@nb.njit(cache=True)
def stiffness_rows(faces, W, adj, cnt, verts, rows):
    """Gershgorin row bounds of :func:`sim.relax.stiffness_bound` for ``verts`` only,
    gathered in increasing face order (the same sums)."""
    for k in range(verts.shape[0]):
        v = verts[k]
        r = 0.0
        for j in range(cnt[v]):
            e = adj[v, j]
            f = e // 3
            i = e - 3 * f
            r0, r1, r2 = stiffness_terms(W, f)
            r += r0 if i == 0 else (r1 if i == 1 else r2)
        rows[v] = r


@nb.njit(cache=True)
def _add_marked(verts, lst, n, mark):
    """Append the unmarked ``verts`` to ``lst[n:]`` and mark them; returns the new n."""
    for k in range(verts.shape[0]):
        v = verts[k]
        if not mark[v]:
            mark[v] = True
            lst[n] = v
            n += 1
    return n


