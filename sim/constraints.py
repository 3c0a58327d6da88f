"""Constraints on the virtual displacement of relaxation (Eq. 4): per-node projectors.

Iben & O'Brien 2009, §4.1 moves every node virtually by ``Δp_n = Δt g_n`` (Eq. 4) and
treats boundaries as free (no action) or fixed (``g_n = 0``).  Two further kinds of
support are expressed here as a projector ``P_n`` applied to the net force before it
moves the node, ``Δp_n = Δt P_n g_n`` (:func:`sim.relax.relax_steps`); everything else
of Eqs. 1–9 is unchanged, and since ``P K P ⪯ K`` the stable step is unchanged too.

* **Bonded layer** (``SimParams.bonded``) — a departure from the paper, for glaze and
  other layers bonded to a substrate: ``P_n = I − ν_n ν_nᵀ`` with ``ν_n`` the surface
  normal at the node (area-weighted over its faces).  The paper's membrane is free to
  move along the normal, so on a curved surface hoop tension relaxes by the surface
  virtually shrinking inward (a cylinder's radius shrinking), which leaves the axial
  stress to open cracks around the hoop: rings, not a crackle network.  A glaze cannot
  leave its pot: stress relaxes only by motion within the surface.  On a flat surface
  the forces lie in the plane and nothing changes.
* **Symmetric open boundary** (``SimParams.open_boundary = "symmetric"``) — also a
  departure, for tiles cut out of a larger field: the open boundary is a mirror plane,
  the node may slide along the boundary but not across it (the displacement along the
  in-surface conormal is removed; at a corner, where the boundary turns by more than
  about 60°, both directions are held).  A free edge relieves the stress across it, so
  cracks meet it at right angles and a square tile's cracks line up with its sides; the
  mirror plane neither relieves nor adds stress there (it is exact for an uncracked
  field under uniform tension), so a tile shows the field's own pattern.  Crack edges
  are never constrained: they are free boundaries (§4.1).
* **Fixed boundary held along itself** (``SimParams.fixed_hold = "along"``) — the
  paper's fixed boundary (§4.1) zeroes the whole force; this variant holds a fixed node
  only along the boundary and lets it move across it.  It is what the fixed base of
  Fig. 5 does for a bonded glaze: the foot holds the length of the glaze's edge (the
  stress along the base cannot relax) while the stress across the edge relaxes as at
  any edge of the layer, so cracks run down to the base and meet it at right angles.
  (Clamping a bonded layer keeps both stresses, and cracks meet the base at any angle.)
* **Substrate shear lag** (``SimParams.bond_length`` ℓ, a bonded layer only) — not a
  projector but a restoring force in the same step (:func:`sim.relax.relax_steps`
  ``anchor``): ``g_n ← P_n (g_n − k u_n)``, ``u_n`` the node's accumulated displacement,
  ``k = 1/ℓ²``, ℓ in mean edge lengths h.  Without it relaxation is a diffusion with
  nothing to stop it: a free or slide-across edge (the glaze's foot) relieves the stress
  across it ever deeper into the layer, ≈ h√t after time t, until the whole cup has lost
  its axial stress and cracks along the axis.  A film bonded to a substrate relieves the
  stress of an edge or a crack only within a shear-lag length of it (a few film
  thicknesses; the shear-lag model of film cracking, Xia & Hutchinson, J. Mech. Phys.
  Solids 48, 2000): with k the steady relief is ``σ₀ e^{−x/ℓ'}``, ℓ' ≈ 0.86 ℓh on
  isotropic meshes (measured, tests/sim/test_constraints.py), whatever the time.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .mesh import FIXED, FREE, CrackMesh

CORNER_EIG = 0.5  #: a boundary direction whose weight in Σ c cᵀ exceeds this is held


@nb.njit(cache=True)
def _bonded_rows(faces, normals, W, verts, ptr, inc, out):
    """``out[v] = I − ν ν`` for ``v`` in ``verts``, ν the area-weighted unit normal of the
    faces ``inc[ptr[k]:ptr[k + 1]]`` (identity when they have no normal)."""
    for k in range(verts.shape[0]):
        v = verts[k]
        x = 0.0
        y = 0.0
        z = 0.0
        for j in range(ptr[k], ptr[k + 1]):
            f = inc[j]
            a = W[f, 12]
            x += a * normals[f, 0]
            y += a * normals[f, 1]
            z += a * normals[f, 2]
        ln = np.sqrt(x * x + y * y + z * z)
        for r in range(3):
            for c in range(3):
                out[v, r, c] = 1.0 if r == c else 0.0
        if ln > 0.0:
            n = (x / ln, y / ln, z / ln)
            for r in range(3):
                for c in range(3):
                    out[v, r, c] -= n[r] * n[c]


class Projectors:
    """The per-node projectors of one pass, kept up to date as cracks change the mesh.

    Parameters
    ----------
    bonded : bool — project out the surface normal (bonded layer).
    symmetric : bool — hold open-boundary nodes across the boundary (mirror plane).
    hold_along : bool — hold fixed-boundary nodes along the boundary only (they must
        then not also be zeroed as fixed nodes: the simulation passes no fixed mask).

    :meth:`update` returns the (N, 3, 3) array for :func:`sim.relax.relax_steps` (None
    when none is set), recomputing only the nodes whose faces changed since the last
    call (``CrackMesh.changed_vertices``).
    """

    def __init__(self, bonded: bool, symmetric: bool, hold_along: bool = False):
        self.bonded = bool(bonded)
        self.symmetric = bool(symmetric)
        self.hold_along = bool(hold_along)
        self._P = np.zeros((0, 3, 3))
        self._mesh: CrackMesh | None = None  # the mesh the rows belong to
        self._n = 0  # nodes computed so far

    @property
    def active(self) -> bool:
        return self.bonded or self.symmetric or self.hold_along

    def update(self, mesh: CrackMesh) -> np.ndarray | None:
        if not self.active:
            return None
        N = mesh.n_vertices
        old = self._P.shape[0]
        if old < N:
            grown = np.zeros((max(N, 2 * old), 3, 3))
            grown[:old] = self._P
            self._P = grown
        if self._mesh is not mesh:  # first call for this mesh: every node
            verts = np.arange(N, dtype=np.int64)
            self._mesh = mesh
        else:
            verts = np.fromiter(sorted(mesh.changed_vertices | set(range(self._n, N))),
                                np.int64)
        mesh.changed_vertices.clear()
        self._n = N
        if verts.size:
            self._compute(mesh, verts)
        return self._P[:N]

    def _compute(self, mesh: CrackMesh, verts: np.ndarray) -> None:
        P = self._P
        if self.bonded:
            lists = [mesh.vf[v] for v in verts.tolist()]
            ptr = np.zeros(len(lists) + 1, np.int64)
            ptr[1:] = np.cumsum([len(x) for x in lists])
            inc = np.fromiter((f for x in lists for f in x), np.int64, count=int(ptr[-1]))
            _bonded_rows(mesh.faces, mesh.normals(), mesh.W, verts, ptr, inc, P)
        else:
            P[verts] = np.eye(3)
        flags = mesh.flags[verts]
        if self.symmetric:
            for v in verts[(flags & FREE) != 0].tolist():
                P[v] = _hold(mesh, v, P[v], across=True)
        if self.hold_along:
            for v in verts[(flags & FIXED) != 0].tolist():
                P[v] = _hold(mesh, v, P[v], across=False)


def _hold(mesh: CrackMesh, v: int, Pv: np.ndarray, across: bool) -> np.ndarray:
    """``Pv`` with motion across (``across``) or along v's boundary removed.

    Each boundary edge (v, z) that is not a crack edge, of face f, contributes its
    in-surface conormal ``c = (p_z − p_v) × n_f`` (across) or its direction ``p_z − p_v``
    (along), normalised; the eigenvectors of ``Σ c cᵀ`` whose eigenvalue exceeds
    ``CORNER_EIG`` are held: one on a straight or gently bent boundary, two at a corner.
    """
    S = np.zeros((3, 3))
    for z in mesh.boundary_neighbours(v):
        if mesh.is_crack_edge(v, z):
            continue
        c = mesh.offset(v, z)
        if across:
            c = np.cross(c, mesh.normals()[mesh.faces_on_edge(v, z)[0]])
        ln = np.linalg.norm(c)
        if ln > 0:
            c /= ln
            S += np.outer(c, c)
    lam, U = np.linalg.eigh(S)
    out = Pv.copy()
    for k in range(3):
        if lam[k] > CORNER_EIG:
            u = out @ U[:, k]  # keep the projector's range orthonormal
            lu = np.linalg.norm(u)
            if lu > 1e-9:
                u /= lu
                out -= np.outer(u, u)
    return out
