"""The cracking mesh: arrays, topology, parameterisation and the crack record.

Iben & O'Brien 2009, §3.1 and §4.3.

A :class:`CrackMesh` is the one stateful object of the simulation.  It holds

* vertex arrays: positions (N, 3), boundary flags, the *root* of each vertex (the
  vertex it was duplicated from when a crack separated it, itself otherwise), the Eq. 14
  residual tensor and the accumulated virtual displacement (Eq. 15);
* face arrays: vertex indices (M, 3, counter-clockwise), frame ``E``, β columns ``G``,
  deformation gradient ``F``, area, stress and stress rate (packed σ11, σ22, σ12);
* the parameterisation: every face lies inside one face of a *parameter mesh*
  (``face_param``, (M,)), and every face corner carries its barycentric coordinates in
  that parameter face (``corner_bary``, (M, 3, 3)).  Splits interpolate them linearly,
  which is exact because a split point is the same affine combination of the edge's
  end points in 3-D and in barycentric coordinates;
* topology: vertex → incident faces, and an edge map keyed by the *roots* of the two
  end points, so that the two sides of a crack (different vertices, same roots) stay
  findable as one geometric edge;
* the crack record: one entry per crack edge (root pair, birth event, simulated time,
  pass index) and the set of crack tips.

Growable arrays grow by a quarter of their capacity; kernels receive views of the live part.
Derived per-face geometry is recomputed only for faces a crack touched
(:meth:`update_geometry`), never globally.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import geometry, periodic, separation
from .topology import initial_topology

# Vertex boundary flags (bit mask).
FREE = 1  #: on an open mesh boundary, free (§4.1: needs no special treatment)
FIXED = 2  #: on a fixed boundary: zero net force during relaxation (§4.1)
CRACK = 4  #: on a crack (a side of a crack edge, or a crack tip)

# Tolerances, each with its reason.
BARY_TOL = 1e-9  #: barycentric coordinates may undershoot 0 / miss sum 1 by rounding only
POS_TOL = 1e-9  #: position reproduction error, relative to the mesh's bounding-box size
AREA_FLOOR = 1e-3  #: validate(): faces made by cracking are ≥ this × mean input area


@dataclass(frozen=True)
class SimResult:
    """Plain-array snapshot of a cracked mesh (what the baker consumes).

    Attributes
    ----------
    positions : (N, 3) float64 — vertex positions (unchanged by the simulation).
    faces : (M, 3) int64 — counter-clockwise triangles; crack sides use distinct vertices.
    vertex_root : (N,) int64 — the vertex each one was duplicated from (itself if not).
    vertex_flags : (N,) uint8 — bit mask of FREE, FIXED, CRACK.
    face_param : (M,) int64 — parameter-mesh face containing each face.
    corner_bary : (M, 3, 3) float64 — barycentric coordinates of each corner in it.
    stress : (M, 2, 2) float64 — final stress, in each face's frame.
    frames : (M, 3, 2) float64 — each face's in-plane orthonormal frame (world).
    displacement : (N, 3) float64 — accumulated virtual displacement Σ Δt·g (Eq. 15, γ=1).
    crack_roots : (E, 2) int64 — root vertex ids of each crack edge.
    crack_side_a, crack_side_b : (E, 2) int64 — the vertex pairs of its two sides
        (−1 where a side has no face, which the simulation never produces).
    crack_event : (E,) int64 — event index that created the edge (1-based).
    crack_time : (E,) float64 — simulated time of that event.
    crack_pass : (E,) int64 — pass index of that event.
    tips : (T,) int64 — crack-tip vertices.
    n_events, n_relax_steps : int; sim_time : float; stop_reason : str.
    period : (Lx, Ly) or None — the periodic cell of a flat-torus domain
        (:mod:`sim.periodic`): positions are wrapped into it and every edge vector is
        the minimum image.  None for an ordinary mesh.
    """

    positions: np.ndarray
    faces: np.ndarray
    vertex_root: np.ndarray
    vertex_flags: np.ndarray
    face_param: np.ndarray
    corner_bary: np.ndarray
    stress: np.ndarray
    frames: np.ndarray
    displacement: np.ndarray
    crack_roots: np.ndarray
    crack_side_a: np.ndarray
    crack_side_b: np.ndarray
    crack_event: np.ndarray
    crack_time: np.ndarray
    crack_pass: np.ndarray
    tips: np.ndarray
    n_events: int
    n_relax_steps: int
    sim_time: float
    stop_reason: str
    period: tuple[float, float] | None = None

    def crack_segments(self) -> np.ndarray:
        """(E, 2, 3) end points of every crack edge (on a periodic domain the second end
        is the first plus the minimum-image offset, so it may lie outside the cell)."""
        s = self.positions[self.crack_roots]
        if self.period is not None:
            s[:, 1] = s[:, 0] + periodic.min_image(s[:, 1] - s[:, 0], self.period)
        return s

    def crack_length(self) -> float:
        """Total length of all crack edges (mesh units)."""
        s = self.crack_segments()
        return float(np.linalg.norm(s[:, 1] - s[:, 0], axis=1).sum())


def _grow(a: np.ndarray, need: int) -> np.ndarray:
    if need <= a.shape[0]:
        return a
    # by a quarter, not double: still amortised O(1) per element, and a 1M-triangle mesh
    # that cracks a few per cent more faces does not double its ~700 MB of face arrays
    cap = max(need, a.shape[0] + a.shape[0] // 4, 16)
    b = np.zeros((cap,) + a.shape[1:], dtype=a.dtype)
    b[: a.shape[0]] = a
    return b


class CrackMesh:
    """A triangle mesh that cracks (see module docstring).

    Parameters
    ----------
    positions : (N, 3) array_like of float — vertex positions.
    faces : (M, 3) array_like of int — counter-clockwise triangles, edge-manifold and
        consistently oriented.
    face_param : (M,) array_like of int, optional — parameter face of each face.  By
        default the parameter mesh is the input itself (face ``i`` ↦ parameter face ``i``).
    corner_bary : (M, 3, 3) array_like of float, optional — barycentric coordinates of
        each corner in its parameter face (identity rows by default).
    param_positions, param_faces : optional — the parameter mesh, used by
        :meth:`validate` to check that barycentric coordinates reproduce positions.  Give
        them only when the mesh lies exactly on the parameter mesh (the default case);
        leave them out when the positions were lifted off it (the baker's refinement).
    fixed : (N,) array_like of bool, optional — fixed-boundary vertices (§4.1).
    beta_clamp_factor : float — β conditioning threshold as a multiple of the mean
        singular value of the input faces' β (§4.3).
    condition_input : bool — also condition input faces above the threshold (slivers of
        a simplified mesh); the paper conditions only faces made by cracking (default).
    period : (Lx, Ly), optional — a periodic domain (flat torus, :mod:`sim.periodic`):
        positions are wrapped into [0, Lx) × [0, Ly) and every edge vector is taken at
        its minimum image, here, in crack insertion and in ``sim.post``.  Every face must
        be far smaller than the period.
    """

    def __init__(self, positions, faces, *, face_param=None, corner_bary=None,
                 param_positions=None, param_faces=None, fixed=None,
                 beta_clamp_factor: float = 3.0, condition_input: bool = False,
                 period=None):
        pos = np.ascontiguousarray(positions, dtype=np.float64)
        fcs = np.ascontiguousarray(faces, dtype=np.int64)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 3:
            raise ValueError(f"positions: expected an (N, 3) float array with N ≥ 3, got {pos.shape}")
        if fcs.ndim != 2 or fcs.shape[1] != 3 or fcs.shape[0] < 1:
            raise ValueError(f"faces: expected an (M, 3) int array with M ≥ 1, got {fcs.shape}")
        if not np.all(np.isfinite(pos)):
            raise ValueError("positions: expected finite coordinates, found NaN or inf")
        if fcs.min() < 0 or fcs.max() >= pos.shape[0]:
            raise ValueError(f"faces: expected vertex indices in [0, {pos.shape[0]}), "
                             f"got [{fcs.min()}, {fcs.max()}]")
        if beta_clamp_factor <= 0:
            raise ValueError(f"beta_clamp_factor: expected > 0, got {beta_clamp_factor}")
        N, M = pos.shape[0], fcs.shape[0]
        self.period = periodic.as_period(period)
        if self.period is not None:
            pos = periodic.wrap(pos, self.period)
            longest = float(np.linalg.norm(periodic.min_image(
                pos[np.roll(fcs, -1, axis=1)] - pos[fcs], self.period), axis=2).max())
            if longest > self.period.min() / 3.0:
                raise ValueError(f"faces: expected edges shorter than a third of the period "
                                 f"{tuple(float(x) for x in self.period)} (the minimum image "
                                 f"needs them under half), found {longest:g}")
        areas = geometry.triangle_areas(pos, fcs, self.period)
        ext = float(np.ptp(pos, axis=0).max())
        self.size = ext if ext > 0 else 1.0
        bad = np.nonzero(areas <= 1e-12 * self.size**2)[0]
        if bad.size:
            raise ValueError(f"faces: expected non-degenerate triangles, {bad.size} have zero "
                             f"area (first: face {bad[0]})")

        if face_param is None:
            fp = np.arange(M, dtype=np.int64)
            cb = np.broadcast_to(np.eye(3), (M, 3, 3)).copy()
            if param_positions is None and param_faces is None:
                param_positions, param_faces = pos.copy(), fcs.copy()
        else:
            fp = np.ascontiguousarray(face_param, dtype=np.int64)
            cb = np.ascontiguousarray(corner_bary, dtype=np.float64)
            if fp.shape != (M,):
                raise ValueError(f"face_param: expected shape ({M},), got {fp.shape}")
            if cb.shape != (M, 3, 3):
                raise ValueError(f"corner_bary: expected shape ({M}, 3, 3), got {cb.shape}")
        self.param_positions = None if param_positions is None else np.asarray(param_positions, float)
        self.param_faces = None if param_faces is None else np.asarray(param_faces, np.int64)

        # -- vertex arrays
        self._pos = pos.copy()
        self._flags = np.zeros(N, np.uint8)
        self._root = np.arange(N, dtype=np.int64)
        self._residual = np.zeros((N, 6))
        self._disp = np.zeros((N, 3))
        self._kappa = np.zeros(N)  # fan response κ (sim.separation), length units
        self.n_vertices = N
        # -- face arrays
        self._faces = fcs.copy()
        self._E = np.zeros((M, 3, 2))
        self._normal = np.zeros((M, 3))  # unit normal e1 × e2 (children inherit it)
        self._W = np.zeros((M, geometry.W_COLS))  # packed G, F, area (sim.geometry)
        self._stress = np.zeros((M, 3))
        self._rate = np.zeros((M, 3))
        self._sepscale = np.ones(M)  # per-face multiplier of ζ (§4.2.3), inherited
        self._param = fp.copy()
        self._origin = np.arange(M, dtype=np.int64)  # the input face each face descends from
        self._bary = cb.copy()
        self._cracked = np.zeros(M, bool)  # made or changed by cracking
        self._clamped = np.zeros(M, bool)  # β conditioned (§4.3): cracked faces, input slivers
        self.n_faces = M
        self.n_input_faces = M
        # -- topology
        self.vf, self.edge_faces, once = initial_topology(fcs, N)
        # -- crack record
        self.crack_index: dict[tuple[int, int], int] = {}
        self._ce_roots = np.zeros((0, 2), np.int64)
        self._ce_event = np.zeros(0, np.int64)
        self._ce_time = np.zeros(0)
        self._ce_pass = np.zeros(0, np.int64)
        self.n_crack_edges = 0
        self.tips: dict[int, None] = {}  # insertion-ordered set
        self._dirty: set[int] = set()
        # vertices whose faces update_geometry recomputed, for consumers that cache
        # per-vertex data (sim.constraints); they clear it
        self.changed_vertices: set[int] = set()
        self.revision = 0  #: counts update_geometry calls that changed faces (sim.chunks)
        #: (vertices, ptr, faces) of the last such call: the vertices whose fans changed,
        #: and their faces ``faces[ptr[k]:ptr[k + 1]]`` (sim.chunks updates from it)
        self.last_update: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

        # boundary flags
        fixed_mask = np.zeros(N, bool) if fixed is None else np.asarray(fixed, bool)
        if fixed_mask.shape != (N,):
            raise ValueError(f"fixed: expected a boolean mask of shape ({N},), got {fixed_mask.shape}")
        on_bnd = np.zeros(N, bool)
        on_bnd[once.ravel()] = True
        self._flags[on_bnd & fixed_mask] |= FIXED
        self._flags[on_bnd & ~fixed_mask] |= FREE

        # geometry of the input, β threshold from its mean singular value (§4.3)
        geometry.update_elements(self._pos, self._faces, np.arange(M, dtype=np.int64), self._E,
                                 self._W, self._cracked, 0.0, True, self.period)
        self._normal[:M] = np.cross(self._E[:M, :, 0], self._E[:M, :, 1])
        self.mean_input_area = float(self.area.mean())
        self.mean_edge_length = geometry.mean_edge_length(pos, fcs, self.period)
        sv = geometry.singular_values(self.G)
        self.beta_clamp = float(beta_clamp_factor * sv.mean())
        # The paper conditions only faces made by cracking.  With condition_input, input
        # slivers are conditioned too: a simplified mesh has some (refining keeps their
        # angles), and one sliver would otherwise set a tiny stable Δt for the whole mesh.
        slivers = np.nonzero(sv[:, 0] > self.beta_clamp)[0] if condition_input else []
        if len(slivers):
            self._clamped[slivers] = True
            geometry.update_elements(self._pos, self._faces, slivers.astype(np.int64), self._E,
                                     self._W, self._clamped, self.beta_clamp, False,
                                     self.period)
        ptr, inc = separation.incident_csr(self.faces, N)
        separation.fan_response(self.faces, self.W, np.arange(N, dtype=np.int64), ptr, inc,
                                self._kappa)

    # ------------------------------------------------------------------ views
    @property
    def positions(self) -> np.ndarray:
        return self._pos[: self.n_vertices]

    @property
    def faces(self) -> np.ndarray:
        return self._faces[: self.n_faces]

    @property
    def flags(self) -> np.ndarray:
        return self._flags[: self.n_vertices]

    @property
    def root(self) -> np.ndarray:
        return self._root[: self.n_vertices]

    @property
    def stress(self) -> np.ndarray:
        return self._stress[: self.n_faces]

    @property
    def rate(self) -> np.ndarray:
        return self._rate[: self.n_faces]

    @property
    def separation_scale(self) -> np.ndarray:
        """(M,) per-face multiplier of the separation tensor (§4.2.3), writable view."""
        return self._sepscale[: self.n_faces]

    @property
    def frames(self) -> np.ndarray:
        return self._E[: self.n_faces]

    @property
    def face_origin(self) -> np.ndarray:
        """(M,) int64 — the input face each face descends from (a split's children keep
        their parent's; :mod:`sim.chunks` keeps them in their parent's chunk)."""
        return self._origin[: self.n_faces]

    @property
    def W(self) -> np.ndarray:
        """(M, 13) packed element data for the kernels (see :mod:`sim.geometry`)."""
        return self._W[: self.n_faces]

    @property
    def G(self) -> np.ndarray:
        """(M, 3, 2) β[:, :2] of Eq. 2 (view)."""
        return self._W[: self.n_faces, geometry.W_G:geometry.W_G + 6].reshape(-1, 3, 2)

    @property
    def F(self) -> np.ndarray:
        """(M, 3, 2) deformation gradient of Eq. 7 at rest (view)."""
        return self._W[: self.n_faces, geometry.W_F:geometry.W_F + 6].reshape(-1, 3, 2)

    @property
    def area(self) -> np.ndarray:
        """(M,) triangle areas (view)."""
        return self._W[: self.n_faces, geometry.W_AREA]

    @property
    def residual(self) -> np.ndarray:
        return self._residual[: self.n_vertices]

    @property
    def kappa(self) -> np.ndarray:
        """(N,) fan response κ_n normalising ζ (:func:`sim.separation.fan_response`)."""
        return self._kappa[: self.n_vertices]

    @property
    def displacement(self) -> np.ndarray:
        return self._disp[: self.n_vertices]

    @property
    def fixed(self) -> np.ndarray:
        return (self.flags & FIXED) != 0

    @property
    def face_param(self) -> np.ndarray:
        return self._param[: self.n_faces]

    @property
    def corner_bary(self) -> np.ndarray:
        return self._bary[: self.n_faces]

    def centroids(self) -> np.ndarray:
        """(M, 3) face centroids (of the unwrapped faces, wrapped into the periodic cell)."""
        if self.period is not None:
            return periodic.face_centroids(self.positions, self.faces, self.period)
        return self.positions[self.faces].mean(axis=1)

    def offset(self, u, w) -> np.ndarray:
        """Edge vector(s) ``p_w − p_u`` (minimum image on a periodic domain)."""
        d = self._pos[w] - self._pos[u]
        if self.period is not None:  # inline: called per fan corner in crack insertion
            L = self.period
            d[..., :2] -= L * np.round(d[..., :2] / L)
        return d

    def normals(self) -> np.ndarray:
        """(M, 3) unit face normals (e1 × e2 of each frame)."""
        return self._normal[: self.n_faces]

    # --------------------------------------------------------------- topology
    def edge_key(self, u: int, w: int) -> tuple[int, int]:
        """Key of the geometric edge (u, w): its sorted root vertex ids."""
        a, b = int(self._root[u]), int(self._root[w])
        return (a, b) if a < b else (b, a)

    def faces_on_edge(self, u: int, w: int) -> list[int]:
        """Faces that contain the actual vertices u and w (one side of a crack)."""
        out = []
        for f in self.edge_faces.get(self.edge_key(u, w), ()):
            fv = self._faces[f]
            if (fv[0] == u or fv[1] == u or fv[2] == u) and (fv[0] == w or fv[1] == w or fv[2] == w):
                out.append(f)
        return out

    def is_crack_edge(self, u: int, w: int) -> bool:
        return self.edge_key(u, w) in self.crack_index

    def vertex_edges(self, v: int) -> dict[int, int]:
        """Neighbours z of v mapped to how many faces share the actual edge (v, z)."""
        cnt: dict[int, int] = {}
        faces = self._faces
        for f in self.vf[v]:
            for z in faces[f].tolist():
                if z != v:
                    cnt[z] = cnt.get(z, 0) + 1
        return cnt

    def boundary_neighbours(self, v: int) -> list[int]:
        """Neighbours z such that (v, z) is a boundary edge (free, fixed or crack side)."""
        return [z for z, c in self.vertex_edges(v).items() if c == 1]

    def is_tip(self, v: int) -> bool:
        """Crack tip: boundary edges only from one crack edge (angle 360° > 270°, §5)."""
        bn = self.boundary_neighbours(v)
        if len(bn) != 2 or not all(self.is_crack_edge(v, z) for z in bn):
            return False
        return self.edge_key(v, bn[0]) == self.edge_key(v, bn[1])

    def face_area_now(self, f: int) -> float:
        """Area of face f from current positions (valid even before update_geometry)."""
        p = self._pos[self._faces[f]]
        a, b = periodic.min_image(p[1:] - p[0], self.period)
        return 0.5 * float(np.linalg.norm(np.cross(a, b)))

    # ------------------------------------------------------------------ edits
    def _new_vertex(self, like: int, pos: np.ndarray, root: int | None) -> int:
        v = self.n_vertices
        for name in ("_pos", "_flags", "_root", "_residual", "_disp", "_kappa"):
            setattr(self, name, _grow(getattr(self, name), v + 1))
        self._pos[v] = pos
        self._flags[v] = 0
        self._root[v] = v if root is None else root
        self._residual[v] = 0.0
        self._disp[v] = self._disp[like]
        self.vf.append([])
        self.n_vertices = v + 1
        return v

    def _new_face_like(self, f: int) -> int:
        g = self.n_faces
        for name in ("_faces", "_E", "_normal", "_W", "_stress", "_rate", "_sepscale", "_param",
                     "_origin", "_bary", "_cracked", "_clamped"):
            setattr(self, name, _grow(getattr(self, name), g + 1))
        # A child inherits its parent's frame, stress, rate and parameter face.
        self._E[g] = self._E[f]
        self._normal[g] = self._normal[f]
        self._stress[g] = self._stress[f]
        self._rate[g] = self._rate[f]
        self._sepscale[g] = self._sepscale[f]
        self._param[g] = self._param[f]
        self._origin[g] = self._origin[f]
        self.n_faces = g + 1
        return g

    def add_crack_edge(self, u: int, w: int, event: int, time: float, pass_index: int) -> int:
        """Record (u, w) as a crack edge; returns its id. Does not separate the sides."""
        key = self.edge_key(u, w)
        if key in self.crack_index:
            return self.crack_index[key]
        e = self.n_crack_edges
        self._ce_roots = _grow(self._ce_roots, e + 1)
        self._ce_event = _grow(self._ce_event, e + 1)
        self._ce_time = _grow(self._ce_time, e + 1)
        self._ce_pass = _grow(self._ce_pass, e + 1)
        self._ce_roots[e] = key
        self._ce_event[e] = event
        self._ce_time[e] = time
        self._ce_pass[e] = pass_index
        self.crack_index[key] = e
        self.n_crack_edges = e + 1
        return e

    def split_edge(self, a: int, b: int, t: float, primary_face: int) -> list[int]:
        """Insert a vertex at ``(1 − t)·a + t·b`` on the geometric edge (a, b).

        Every face on the edge is split in two, on both sides of a crack when the edge
        is a crack edge (each side gets its own copy of the new vertex, same root), so
        the two sides of every crack edge keep matching vertex pairs.

        Returns the new vertices; the first is the one on ``primary_face``'s side.
        """
        key = self.edge_key(a, b)
        ra = int(self._root[a])
        faces = self.edge_faces.pop(key)
        # group by actual end points (one group per crack side)
        groups: dict[tuple[int, int], list[int]] = {}
        for f in faces:
            ends = [int(z) for z in self._faces[f] if int(self._root[z]) in key]
            if int(self._root[ends[0]]) != ra:
                ends.reverse()
            groups.setdefault((ends[0], ends[1]), []).append(f)
        order = sorted(groups, key=lambda p: 0 if primary_face in groups[p] else 1)
        is_crack = key in self.crack_index
        # on a periodic domain: along the minimum image, wrapped back into the cell
        x = periodic.wrap(self._pos[a] + t * self.offset(a, b), self.period)
        boundary = len(faces) == 1 and not is_crack
        new: list[int] = []
        for ua, ub in order:
            y = self._new_vertex(ua, x, new[0] if new else None)
            if is_crack:
                self._flags[y] = CRACK
            elif boundary:
                both_fixed = (self._flags[ua] & FIXED) and (self._flags[ub] & FIXED)
                self._flags[y] = FIXED if both_fixed else FREE
            self._disp[y] = (1.0 - t) * self._disp[ua] + t * self._disp[ub]
            for f in groups[(ua, ub)]:
                self._split_face(f, key, y, ra, t)
            new.append(y)
        if is_crack:
            # the crack record entry becomes two entries with the same birth
            e = self.crack_index.pop(key)
            k1 = self.edge_key(a, new[0])
            self._ce_roots[e] = k1
            self.crack_index[k1] = e
            self.add_crack_edge(new[0], b, int(self._ce_event[e]), float(self._ce_time[e]),
                                int(self._ce_pass[e]))
        return new

    def _split_face(self, f: int, key: tuple[int, int], y: int, ra: int, t: float) -> None:
        """Split face f along its edge with root key ``key`` at new vertex y."""
        fv = self._faces[f].copy()
        k = next(i for i in range(3) if self.edge_key(fv[i], fv[(i + 1) % 3]) == key)
        uk, uk1, w = int(fv[k]), int(fv[(k + 1) % 3]), int(fv[(k + 2) % 3])
        s = t if int(self._root[uk]) == ra else 1.0 - t
        g = self._new_face_like(f)
        bary = self._bary[f].copy()
        by = (1.0 - s) * bary[k] + s * bary[(k + 1) % 3]
        # f ← (uk, y, w) in f's own corner order; g = (y, uk1, w): orientation kept
        self._faces[f, (k + 1) % 3] = y
        self._bary[f, (k + 1) % 3] = by
        self._faces[g] = (y, uk1, w)
        self._bary[g] = (by, bary[(k + 1) % 3], bary[(k + 2) % 3])
        self._cracked[f] = self._cracked[g] = True
        self._clamped[f] = self._clamped[g] = True
        self._dirty.add(f)
        self._dirty.add(g)
        # vertex → faces
        self.vf[y].extend((f, g))
        lst = self.vf[uk1]
        lst[lst.index(f)] = g
        self.vf[w].append(g)
        # edge map (keys by roots)
        lst = self.edge_faces[self.edge_key(uk1, w)]
        lst[lst.index(f)] = g
        self.edge_faces.setdefault(self.edge_key(uk, y), []).append(f)
        self.edge_faces.setdefault(self.edge_key(y, uk1), []).append(g)
        self.edge_faces.setdefault(self.edge_key(y, w), []).extend((f, g))

    def separate(self, v: int) -> list[int]:
        """Give each crack-separated wedge of v's fan its own vertex (§4.3).

        The faces around v are grouped into connected wedges through edges (v, z) that
        are shared by two faces and are not crack edges.  The wedge holding v's lowest
        face keeps v; every other wedge gets a copy (same position and root).  Returns
        the copies.
        """
        fl = self.vf[v]
        if len(fl) <= 1:
            return []
        parent = {f: f for f in fl}

        def find(f):
            while parent[f] != f:
                parent[f] = parent[parent[f]]
                f = parent[f]
            return f

        via: dict[int, list[int]] = {}
        faces = self._faces
        for f in fl:
            for z in faces[f].tolist():
                if z != v:
                    via.setdefault(z, []).append(f)
        for z, fs in via.items():
            if len(fs) == 2 and self.edge_key(v, z) not in self.crack_index:
                ra, rb = find(fs[0]), find(fs[1])
                if ra != rb:
                    parent[max(ra, rb)] = min(ra, rb)
        comps: dict[int, list[int]] = {}
        for f in sorted(fl):
            comps.setdefault(find(f), []).append(f)
        if len(comps) == 1:
            return []
        groups = sorted(comps.values(), key=min)
        self._dirty.update(groups[0])  # v's fan shrank: its κ must be recomputed
        self._flags[v] |= CRACK
        copies = []
        for grp in groups[1:]:
            c = self._new_vertex(v, self._pos[v], int(self._root[v]))
            self._flags[c] = self._flags[v]
            for f in grp:
                row = faces[f].tolist()
                faces[f, row.index(v)] = c
                self._dirty.add(f)
            self.vf[c] = grp
            copies.append(c)
        self.vf[v] = groups[0]
        return copies

    # -------------------------------------------------------------- geometry
    def update_geometry(self) -> int:
        """Recompute G, F and area of every face changed since the last call, and κ of
        their vertices.

        Faces keep their frames (inherited from the parent); β of cracked faces is
        conditioned (§4.3).  Returns the number of faces updated.
        """
        if not self._dirty:
            return 0
        idx = np.fromiter(sorted(self._dirty), dtype=np.int64)
        self._dirty.clear()
        self.revision += 1
        geometry.update_elements(self._pos, self._faces, idx, self._E, self._W, self._clamped,
                                 self.beta_clamp, False, self.period)
        verts = np.unique(self._faces[idx])
        self.changed_vertices.update(verts.tolist())
        lists = [self.vf[v] for v in verts.tolist()]
        ptr = np.zeros(len(lists) + 1, np.int64)
        ptr[1:] = np.cumsum([len(x) for x in lists])
        inc = np.fromiter((f for x in lists for f in x), np.int64, count=int(ptr[-1]))
        separation.fan_response(self._faces, self._W, verts, ptr, inc, self._kappa)
        self.last_update = (verts, ptr, inc)
        return idx.size

    @property
    def dirty_faces(self) -> set[int]:
        return self._dirty

    # ------------------------------------------------------------- snapshot
    def crack_sides(self) -> tuple[np.ndarray, np.ndarray]:
        """(E, 2) vertex pairs of the two sides of every crack edge, in root order."""
        E = self.n_crack_edges
        sa = -np.ones((E, 2), np.int64)
        sb = -np.ones((E, 2), np.int64)
        for key, e in self.crack_index.items():
            sides = []
            for f in self.edge_faces.get(key, ()):
                fv = self._faces[f]
                pair = [None, None]
                for z in fv:
                    if self._root[z] == key[0]:
                        pair[0] = int(z)
                    elif self._root[z] == key[1]:
                        pair[1] = int(z)
                sides.append(pair)
            if sides:
                sa[e] = sides[0]
            if len(sides) > 1:
                sb[e] = sides[1]
        return sa, sb

    def result(self, *, n_events: int, n_relax_steps: int, sim_time: float,
               stop_reason: str) -> SimResult:
        """Snapshot of the current state as plain arrays (copies)."""
        E = self.n_crack_edges
        sa, sb = self.crack_sides()
        s = self.stress
        stress = np.empty((self.n_faces, 2, 2))
        stress[:, 0, 0] = s[:, 0]
        stress[:, 1, 1] = s[:, 1]
        stress[:, 0, 1] = stress[:, 1, 0] = s[:, 2]
        return SimResult(
            positions=self.positions.copy(), faces=self.faces.copy(),
            vertex_root=self.root.copy(), vertex_flags=self.flags.copy(),
            face_param=self.face_param.copy(), corner_bary=self.corner_bary.copy(),
            stress=stress, frames=self.frames.copy(), displacement=self.displacement.copy(),
            crack_roots=self._ce_roots[:E].copy(), crack_side_a=sa, crack_side_b=sb,
            crack_event=self._ce_event[:E].copy(), crack_time=self._ce_time[:E].copy(),
            crack_pass=self._ce_pass[:E].copy(),
            tips=np.fromiter(self.tips, dtype=np.int64, count=len(self.tips)),
            n_events=n_events, n_relax_steps=n_relax_steps, sim_time=sim_time,
            stop_reason=stop_reason,
            period=None if self.period is None else tuple(float(x) for x in self.period))
