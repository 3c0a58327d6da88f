"""Fixed face chunks: the global kernels on every core, with the same sums on any number.

The global kernels (relaxation, Eqs. 4–9; separation, Eq. 3; the stiffness bound) each
make one pass over the faces that *scatters* per-corner terms into per-node sums.  Two
threads may not add into one node at once, and per-thread copies of the sums would make
the rounding depend on the thread count.  Instead the faces are cut into fixed chunks
(:func:`chunk_size` consecutive input faces and the faces cracks split off them: a
function of the mesh only, never of the thread count), and

* a node whose faces all lie in one chunk (*interior*) is summed in place by that chunk,
  in increasing face order (a chunk's faces are kept as runs of consecutive faces, each
  run all with or all without a corner at a shared node, so the face loops carry no
  branch);
* a node with faces in several chunks (*shared*) gets no scatter: each of its corners
  writes its term into its own slot, and a per-node pass adds the slots in increasing
  face order, starting from 0.

The chunks run in parallel (numba ``prange``), the nodes too; nothing depends on which
thread runs what, so the results are identical for every thread count (tested), and a
mesh of one chunk runs the one-thread scatter itself.  Every node adds its terms in the
plain scatter's order, but a shared node's terms are rounded before they are added,
where the scatter may fuse the multiply and the add (fastmath's contraction): a mesh of
several chunks rounds a little differently from the plain scatter (≤ 5e-16 on unit
stresses).  Compiled without contraction and reassociation the two are
bit-identical (checked), at 8–10 % of the step's speed; that was not taken.

Faces are numbered spatially (the input's order, or :func:`sim.periodic.spatial_order`),
and a split's children join their parent's chunk, so a chunk is a band of the surface and
only the nodes along the bands' borders are shared (~4 % at 300k triangles).

A crack changes the fans of a few nodes only, so :class:`Chunks` is updated in place
after each round (:meth:`Chunks.update`: the changed nodes' rows are rewritten, shared
rows appended to a slot pool that is compacted when half of it is dead) instead of
rebuilt.  The same state keeps each node's Gershgorin row of the stiffness
bound (:func:`sim.relax.stiffness_bound`), summed over its faces in increasing order, so
the loop's per-round Δt check costs the changed rows and one maximum.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .relax import stiffness_terms
from .separation import incident_csr

CHUNK_FACES = 16384  #: faces per chunk at least: a mesh under 2 × this is one chunk
MAX_CHUNKS = 64  #: chunks at most (enough for 64 threads; split children join their parent's)


def several_chunks(n_faces: int) -> bool:
    """Whether a mesh of ``n_faces`` faces is cut into more than one chunk (from
    2 × :data:`CHUNK_FACES` on; below, the kernels run the plain one-thread scatter)."""
    return n_faces >= 2 * CHUNK_FACES


def chunk_size(n_faces: int) -> int:
    """Faces per chunk for a mesh of ``n_faces`` (the thread count does not enter)."""
    n = min(max(n_faces // CHUNK_FACES, 1), MAX_CHUNKS)
    return -(-n_faces // n) if n_faces else 1


@nb.njit(cache=True)
def _add_face(f, t, c, r, chi, clo, cmix, cptr):
    """Append face f (touch flag t) to chunk c's runs, of which r are written."""
    if r > cptr[c] and f == chi[r - 1] and t == cmix[r - 1]:
        chi[r - 1] = f + 1
        return r
    clo[r] = f
    chi[r] = f + 1
    cmix[r] = t
    return r + 1


@nb.njit(cache=True)
def _chunk_lists(origin, touch, size, n_chunks, n_base):
    """Faces grouped by chunk (``origin // size``) as runs of consecutive faces, in
    increasing face order: (cptr, clo, chi, cmix) with chunk c's runs ``cptr[c] …
    cptr[c + 1] − 1``, run r the faces ``clo[r] … chi[r] − 1``, all with ``touch`` equal
    to ``cmix[r]``.  Runs, not a face list: the kernels loop over face numbers directly
    (an index per face cost 6–8 % of a step), and a chunk's faces are a few long runs
    (its band) plus the cracks' children, appended at the end.

    The first ``n_base`` faces are the input's (``origin[f] = f``: splits append their
    children), so chunk c's are the range ``[c·size, (c + 1)·size)``; only the faces
    after them are bucketed by origin (a round rebuilds the lists: this keeps it to a
    pass over the touch flags and the children)."""
    M = origin.shape[0]
    nb_ = min(n_base, M)
    cnt = np.zeros(n_chunks + 1, np.int64)
    for f in range(nb_, M):
        cnt[origin[f] // size + 1] += 1
    for c in range(n_chunks):
        cnt[c + 1] += cnt[c]
    fill = cnt[:n_chunks].copy()
    order = np.empty(M - nb_, np.int64)  # children by chunk, increasing within each
    for f in range(nb_, M):
        c = origin[f] // size
        order[fill[c]] = f
        fill[c] += 1
    cptr = np.zeros(n_chunks + 1, np.int64)
    clo = np.empty(M, np.int64)
    chi = np.empty(M, np.int64)
    cmix = np.empty(M, np.bool_)
    r = 0
    for c in range(n_chunks):
        cptr[c] = r
        for f in range(min(c * size, nb_), min((c + 1) * size, nb_)):
            r = _add_face(f, touch[f], c, r, chi, clo, cmix, cptr)
        for j in range(cnt[c], cnt[c + 1]):
            f = order[j]
            r = _add_face(f, touch[f], c, r, chi, clo, cmix, cptr)
    cptr[n_chunks] = r
    return cptr, clo[:r].copy(), chi[:r].copy(), cmix[:r].copy()


@nb.njit(cache=True)
def _rows(faces, W, origin, size, verts, ptr, inc, shared, start, count, srow, n_pool, bound):
    """Rewrite the rows of ``verts[k]`` from their faces ``inc[ptr[k]:ptr[k + 1]]`` (any
    order): shared flag, slot row (appended at ``n_pool``) and Gershgorin row.  Returns
    the new pool size, or −1, before writing anything, if the pool is too small (the
    caller rebuilds)."""
    need = n_pool
    for k in range(verts.shape[0]):
        need += ptr[k + 1] - ptr[k]
    if need > srow.shape[0]:
        return -1
    for k in range(verts.shape[0]):
        v = verts[k]
        fs = np.sort(inc[ptr[k]:ptr[k + 1]])
        r = 0.0
        lo = np.int64(1 << 62)
        hi = np.int64(-1)
        for f in fs:
            lo = min(lo, origin[f] // size)
            hi = max(hi, origin[f] // size)
            i = 0
            while faces[f, i] != v:
                i += 1
            r += stiffness_terms(W, f)[i]
        bound[v] = r
        if hi > lo:
            shared[v] = True
            start[v] = n_pool
            count[v] = fs.shape[0]
            for j in range(fs.shape[0]):
                srow[n_pool + j] = fs[j]
            n_pool += fs.shape[0]
        else:
            shared[v] = False
            start[v] = 0
            count[v] = 0
    return n_pool


@nb.njit(cache=True)
def _touch(faces, inc, shared, touch):
    """``touch[f]`` = some corner of face f is at a shared node, for the faces ``inc``."""
    for j in range(inc.shape[0]):
        f = inc[j]
        touch[f] = shared[faces[f, 0]] or shared[faces[f, 1]] or shared[faces[f, 2]]


def _grown(a: np.ndarray, n: int, fill) -> np.ndarray:
    if a.shape[0] >= n:
        return a
    b = np.full(max(n, a.shape[0] + a.shape[0] // 4), fill, a.dtype)
    b[: a.shape[0]] = a
    return b


class Chunks:
    """The face chunks of one mesh during a pass (module notes).

    Attributes
    ----------
    size : input faces per chunk: chunk c holds the faces that descend from input faces
        ``[c·size, (c + 1)·size)`` (``CrackMesh.face_origin``), so a split's children stay
        in their parent's chunk and the chunks stay bands of the surface.
    n_chunks : number of chunks.
    cptr, clo, chi : (n_chunks + 1,), (R,), (R,) int64 — chunk c's faces as runs in
        increasing face order: run r (``cptr[c] ≤ r < cptr[c + 1]``) is the faces
        ``clo[r] … chi[r] − 1``.
    cmix : (R,) bool — the run's faces have a corner at a shared node (:attr:`touch`):
        they write slots; the others scatter plainly.
    shared : (≥N,) bool — nodes with faces in several chunks.
    start, count : (≥N,) int64 — shared node v's slots are ``start[v] … + count[v] − 1``
        (count 0 for interior nodes).
    srow : (≥n_pool,) int32 — the face of each slot, increasing within a row.
    touch : (≥M,) bool — faces with a corner at a shared node.
    n_pool : slots in use, dead rows included (size the slot arrays by it).
    rows : (≥N,) float64 — each node's Gershgorin row of the stiffness (fixed nodes
        included; :meth:`bound` leaves them out).
    revision : the mesh revision (``CrackMesh.revision``) the state describes.
    """

    def __init__(self, mesh, size: int | None = None):
        self.size = chunk_size(mesh.n_faces) if size is None else max(int(size), 1)
        self._build(mesh)

    def _build(self, mesh) -> None:
        N = mesh.n_vertices
        ptr, inc = incident_csr(mesh.faces, N)
        self.shared = np.zeros(N, bool)
        self.start = np.zeros(N, np.int64)
        self.count = np.zeros(N, np.int64)
        self.rows = np.zeros(N)
        self.srow = np.empty(3 * mesh.n_faces, np.int32)
        self.n_pool = _rows(mesh.faces, mesh.W, mesh.face_origin, self.size, np.arange(N),
                            ptr, inc, self.shared, self.start, self.count, self.srow, 0,
                            self.rows)
        self.touch = np.zeros(mesh.n_faces, bool)
        _touch(mesh.faces, inc, self.shared, self.touch)
        self._live = self.n_pool
        self._set(mesh)

    def _set(self, mesh) -> None:
        origin = mesh.face_origin
        self.n_chunks = int(origin.max()) // self.size + 1 if origin.size else 1
        self.cptr, self.clo, self.chi, self.cmix = _chunk_lists(
            origin, self.touch[: mesh.n_faces], self.size, self.n_chunks,
            mesh.n_input_faces)
        self.revision = mesh.revision
        self._n = mesh.n_vertices

    def update(self, mesh, verts: np.ndarray, ptr: np.ndarray, inc: np.ndarray) -> None:
        """Rewrite the rows of the nodes ``verts`` whose fans changed (their faces
        ``inc[ptr[k]:ptr[k + 1]]``), for the mesh at ``mesh.revision``."""
        N = mesh.n_vertices
        self.shared = _grown(self.shared, N, False)
        self.start = _grown(self.start, N, 0)
        self.count = _grown(self.count, N, 0)
        self.rows = _grown(self.rows, N, 0.0)
        self._live -= int(self.count[verts].sum())
        n = _rows(mesh.faces, mesh.W, mesh.face_origin, self.size, verts, ptr, inc,
                  self.shared, self.start, self.count, self.srow, self.n_pool, self.rows)
        if n < 0 or n > 2 * max(self._live + n - self.n_pool, 1024):
            self._build(mesh)  # pool full or half dead: compact (same rows, same results)
            return
        self._live += n - self.n_pool
        self.n_pool = n
        self.touch = _grown(self.touch, mesh.n_faces, False)
        _touch(mesh.faces, inc, self.shared, self.touch)
        self._set(mesh)

    @property
    def arrays(self) -> tuple:
        """``(cptr, clo, chi, cmix, n_chunks, shared, start, count, srow)``: the
        chunked kernels' arguments, in their order."""
        return (self.cptr, self.clo, self.chi, self.cmix, self.n_chunks, self.shared,
                self.start, self.count, self.srow)

    @property
    def shared_fraction(self) -> float:
        """Fraction of the nodes summed through slots."""
        return float(np.count_nonzero(self.shared[: self._n])) / max(self._n, 1)

    def bound(self, zeroed: np.ndarray) -> float:
        """Gershgorin bound on λ_max(K) over the nodes not ``zeroed`` (as
        :func:`sim.relax.gershgorin_bound`, rounded in face order per node)."""
        r = self.rows[: self._n][~zeroed[: self._n]]
        return float(r.max()) if r.size and r.max() > 0 else 0.0


def single(n_faces: int, n_vertices: int):
    """One chunk, no shared nodes: the plain one-thread scatter (small meshes, tests)."""
    c = Chunks.__new__(Chunks)
    c.size, c.n_chunks, c.n_pool, c.revision, c._n, c._live = max(n_faces, 1), 1, 0, -1, \
        n_vertices, 0
    c.cptr = np.array([0, 1], np.int64)
    c.clo = np.array([0], np.int64)
    c.chi = np.array([n_faces], np.int64)
    c.cmix = np.zeros(1, np.bool_)
    c.touch = np.zeros(n_faces, bool)
    c.shared = np.zeros(n_vertices, bool)
    c.start = np.zeros(n_vertices, np.int64)
    c.count = np.zeros(n_vertices, np.int64)
    c.srow = np.zeros(1, np.int32)
    c.rows = np.zeros(n_vertices)
    return c
