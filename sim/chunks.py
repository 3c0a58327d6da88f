"""Fixed face chunks: the global kernels on every core, with the same sums on any number.

The global kernels (relaxation, Eqs. 4–9; separation, Eq. 3; the stiffness bound) each
make one pass over the faces that *scatters* per-corner terms into per-node sums.  Two
threads may not add into one node at once, and per-thread copies of the sums would make
the rounding depend on the thread count.  Instead the faces are cut into fixed chunks of
consecutive ids (:func:`chunk_size`: a function of the face count only, never of the
thread count), and

* a node whose faces all lie in one chunk (*interior*) is summed in place by that chunk,
  in increasing face order — the order of the one-thread scatter;
* a node with faces in several chunks (*shared*) gets no scatter: each of its corners
  writes its term into its own slot, and a per-node pass adds the slots in increasing
  face order, starting from 0 — again the one-thread order.

The chunks run in parallel (numba ``prange``), the nodes too; nothing depends on which
thread runs what, so the results are identical for every thread count (tested), and a
mesh of one chunk runs the one-thread scatter itself.  Whether a term reaches its node
through a slot or directly can change the last bit of the sum (the compiler may fuse a
multiply-add on one path and not on the other), so a mesh of several chunks rounds a
little differently from the plain scatter; it is deterministic all the same.

Faces are numbered spatially (the input's order, or :func:`sim.periodic.spatial_order`),
so a chunk is a band of the surface and only nodes near the bands' borders, and those of
faces a crack insertion appended, are shared (≈ 6–10 % at 300k triangles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

CHUNK_FACES = 16384  #: faces per chunk at least: a mesh under 2 × this is one chunk
MAX_CHUNKS = 64  #: chunks at most (enough for 64 threads)


def chunk_size(n_faces: int) -> int:
    """Faces per chunk for a mesh of ``n_faces`` (the thread count does not enter)."""
    n = min(max(n_faces // CHUNK_FACES, 1), MAX_CHUNKS)
    return -(-n_faces // n) if n_faces else 1


@dataclass(frozen=True)
class Chunks:
    """The chunking of one mesh state (rebuild when faces change).

    Attributes
    ----------
    size : faces per chunk; chunk c holds faces ``[c·size, (c + 1)·size)``.
    n_chunks : number of chunks (≥ 1).
    sptr : (N + 1,) int64 — slots of shared node v are ``sptr[v] … sptr[v + 1] − 1``,
        in increasing face order (empty rows for interior nodes).
    sidx : (3 M,) int32 — slot of corner ``3 f + i``, or −1 where its node is interior.
    n_slots : number of shared corners.
    """

    size: int
    n_chunks: int
    sptr: np.ndarray
    sidx: np.ndarray
    n_slots: int

    @property
    def shared_fraction(self) -> float:
        """Fraction of the nodes summed through slots."""
        n = self.sptr.shape[0] - 1
        return float(np.count_nonzero(np.diff(self.sptr))) / n if n else 0.0


@nb.njit(cache=True)
def _build(faces, n_vertices, size):
    M = faces.shape[0]
    N = n_vertices
    lo = np.empty(N, np.int64)
    hi = np.empty(N, np.int64)
    deg = np.zeros(N, np.int64)
    lo[:] = M
    hi[:] = -1
    for f in range(M):
        c = f // size
        for i in range(3):
            v = faces[f, i]
            lo[v] = min(lo[v], c)
            hi[v] = max(hi[v], c)
            deg[v] += 1
    sptr = np.empty(N + 1, np.int64)
    sptr[0] = 0
    for v in range(N):
        sptr[v + 1] = sptr[v] + (deg[v] if hi[v] > lo[v] else 0)
    sidx = np.empty(3 * M, np.int32)
    for f in range(M):
        for i in range(3):
            v = faces[f, i]
            if hi[v] > lo[v]:  # deg[v] counts down the row's free slots
                k = sptr[v + 1] - deg[v]
                deg[v] -= 1
                sidx[3 * f + i] = k
            else:
                sidx[3 * f + i] = -1
    return sptr, sidx


def build(faces: np.ndarray, n_vertices: int, size: int | None = None) -> Chunks:
    """The chunking of ``faces`` (M, 3) over ``n_vertices`` nodes (O(M)); ``size``
    overrides :func:`chunk_size` (tests)."""
    size = chunk_size(faces.shape[0]) if size is None else max(int(size), 1)
    sptr, sidx = _build(faces, n_vertices, size)
    return Chunks(size, max(-(-faces.shape[0] // size), 1), sptr, sidx, int(sptr[-1]))


def single(n_faces: int, n_vertices: int) -> Chunks:
    """One chunk, no shared nodes: the plain one-thread scatter (small meshes, tests)."""
    return Chunks(max(n_faces, 1), 1, np.zeros(n_vertices + 1, np.int64),
                  np.full(3 * n_faces, -1, np.int32), 0)
