"""Fixed face chunks (sim.chunks): every kernel on several threads gives the one-thread
result bit for bit, and agrees with the plain scatter to rounding."""

import numba
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, chunks, primitives
from sim import relax, separation
from sim.chebyshev import ChebyshevRelaxation

THREADS = min(2, numba.config.NUMBA_NUM_THREADS)
needs_two = pytest.mark.skipif(THREADS < 2, reason="needs two numba threads")


def _threads(n):
    numba.set_num_threads(n)


@pytest.fixture(autouse=True)
def _restore_threads():
    before = numba.get_num_threads()
    yield
    numba.set_num_threads(before)


def _cracked_mesh(cells=24, events=60):
    """A plane with cracks in it (appended faces and vertices, like a real run)."""
    m = CrackMesh(*primitives.plane(cells, rng=1))
    Simulation(m, 3).run(SimParams(max_events=events), [UniformShrinkage(1.0, jitter=0.05)])
    m.update_geometry()
    return m


def test_chunk_size_depends_on_the_face_count_only():
    assert chunks.chunk_size(1000) == 1000  # one chunk below 2 × CHUNK_FACES
    assert chunks.chunk_size(2 * chunks.CHUNK_FACES - 1) == 2 * chunks.CHUNK_FACES - 1
    M = 304_200
    s = chunks.chunk_size(M)
    assert s >= chunks.CHUNK_FACES and -(-M // s) == M // chunks.CHUNK_FACES
    assert -(-10**8 // chunks.chunk_size(10**8)) == chunks.MAX_CHUNKS


def _rows_of(c, n):
    return [c.srow[c.start[v]:c.start[v] + c.count[v]].tolist() for v in range(n)]


def _assert_chunk_order(c, origin):
    """The runs list every face once: chunk by chunk (``origin // size``), in increasing
    order, each run's faces all with or all without a corner at a shared node."""
    touch = c.touch[: origin.size]
    seen = []
    for ch in range(c.n_chunks):
        runs = range(c.cptr[ch], c.cptr[ch + 1])
        got = [f for r in runs for f in range(c.clo[r], c.chi[r])]
        assert got == np.nonzero(origin // c.size == ch)[0].tolist()
        for r in runs:
            assert c.clo[r] < c.chi[r] and (touch[c.clo[r]:c.chi[r]] == c.cmix[r]).all()
        seen += got
    assert sorted(seen) == list(range(origin.size))


@settings(max_examples=25, deadline=None)
@given(cells=st.integers(3, 14), size=st.integers(1, 90), seed=st.integers(0, 9))
def test_shared_nodes_are_exactly_those_of_several_chunks(cells, size, seed):
    pos, faces = primitives.plane(cells, rng=seed)
    faces = faces[np.random.default_rng(seed).permutation(len(faces))]  # any numbering
    m = CrackMesh(pos, faces)
    N = m.n_vertices
    c = chunks.Chunks(m, size)
    chunk_of = np.arange(len(faces)) // size
    rows = _rows_of(c, N)
    for v in range(N):
        fs = np.nonzero(m.faces == v)[0]
        several = np.unique(chunk_of[fs]).size > 1
        assert c.shared[v] == several
        # shared: one slot per corner, in increasing face order; interior: none
        assert rows[v] == (sorted(fs.tolist()) if several else [])
    assert np.array_equal(c.touch[: m.n_faces], c.shared[m.faces].any(axis=1))
    _assert_chunk_order(c, m.face_origin)
    assert c.bound(m.fixed) == pytest.approx(relax.gershgorin_bound(m.faces, m.W, m.fixed, N),
                                             rel=1e-14)


def _relax(m, ch, n_threads, **kw):
    _threads(n_threads)
    N = m.n_vertices
    s = m.stress.copy()
    g = np.zeros((N, 3))
    d = np.zeros((N, 3))
    relax.relax_steps(m.faces, m.W, s, kw.get("fixed", m.fixed), N, 0.04, 9, kw.get("rate"),
                      g, d, kw.get("proj"), kw.get("anchor", 0.0), ch)
    return s, g, d


@needs_two
@pytest.mark.parametrize("variant", ["free", "constrained"])
def test_relaxation_on_chunks_is_identical_on_every_thread_count(variant):
    m = _cracked_mesh()
    rng = np.random.default_rng(5)
    m.stress[:] += rng.normal(0, 0.2, m.stress.shape)
    N = m.n_vertices
    kw = {}
    if variant == "constrained":
        fixed = np.zeros(N, bool)
        fixed[:9] = True
        proj = np.tile(np.eye(3), (N, 1, 1))
        proj[:, 2, 2] = 0.0
        kw = dict(fixed=fixed, proj=proj, anchor=0.3, rate=rng.normal(0, 0.1, m.stress.shape))
    ch = chunks.Chunks(m, 37)  # many small chunks: a third of the nodes shared
    assert ch.n_chunks > 20 and ch.shared_fraction > 0.2
    one = _relax(m, ch, 1, **kw)
    two = _relax(m, ch, THREADS, **kw)
    plain = _relax(m, None, 1, **kw)
    for a, b, c in zip(one, two, plain):
        assert np.array_equal(a, b)  # bit for bit across thread counts
        assert np.allclose(a, c, rtol=0, atol=1e-12 * max(1.0, np.abs(c).max()))
        assert not np.array_equal(a, m.stress[:0])  # (something was computed)


def test_one_chunk_is_the_plain_scatter_bit_for_bit():
    m = _cracked_mesh()
    m.stress[:] += np.random.default_rng(2).normal(0, 0.2, m.stress.shape)
    one = _relax(m, chunks.Chunks(m, m.n_faces), 1)
    plain = _relax(m, None, 1)
    assert all(np.array_equal(a, b) for a, b in zip(one, plain))


@needs_two
@pytest.mark.parametrize("scaled", [False, True])
def test_separation_on_chunks(scaled):
    m = _cracked_mesh()
    rng = np.random.default_rng(7)
    m.stress[:] += rng.normal(0, 0.3, m.stress.shape)
    N = m.n_vertices
    scale = rng.uniform(0.5, 2.0, m.n_faces) if scaled else None
    ch = chunks.Chunks(m, 41)
    out = []
    for n in (1, THREADS):
        _threads(n)
        z, lam = np.empty((N, 6)), np.empty(N)
        separation.separation(m.faces, m.W, m.stress, N, m.kappa, scale, m.residual, z, lam,
                              0.5, ch)
        out.append((z, lam))
    z0, lam0 = np.empty((N, 6)), np.empty(N)
    separation.separation_tensors(m.faces, m.W, m.stress, N, m.kappa, scale, m.residual, z0,
                                  lam0, 0.5)
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    assert np.allclose(out[0][0], z0, rtol=0, atol=1e-12)
    exact = lam0 > 0.5  # where the eigenvalue is solved (elsewhere a bound ≤ 0.5)
    assert exact.any() and np.allclose(out[0][1][exact], lam0[exact], rtol=0, atol=1e-12)


@needs_two
def test_chebyshev_stages_on_chunks_are_identical_on_every_thread_count():
    m = _cracked_mesh()
    m.stress[:] += np.random.default_rng(3).normal(0, 0.2, m.stress.shape)
    N = m.n_vertices
    ch = chunks.Chunks(m, 33)
    dt = relax.stable_dt(m.faces, m.W, m.fixed, N, 0.9)
    out = []
    for n in (1, THREADS, 1):
        _threads(n)
        s0 = m.stress.copy()
        d = np.zeros((N, 3))
        ChebyshevRelaxation(m).relax(200, dt, m.fixed, None, d, None, 0.0, ch)
        out.append((m.stress.copy(), d))
        m.stress[:] = s0
    assert all(np.array_equal(a, b) for a, b in zip(out[0], out[1]))
    d = np.zeros((N, 3))
    ChebyshevRelaxation(m).relax(200, dt, m.fixed, None, d, None, 0.0, None)
    assert np.allclose(out[0][1], d, rtol=0, atol=1e-12 * np.abs(d).max())


@needs_two
def test_whole_run_on_chunks_gives_the_same_cracks_on_every_thread_count(monkeypatch):
    """A run whose mesh is cut into chunks (made small here) cracks identically on one
    and on two threads: the same crack record and displacement, bit for bit."""
    monkeypatch.setattr(chunks, "CHUNK_FACES", 400)
    records = []
    for n in (1, THREADS):
        _threads(n)
        m = CrackMesh(*primitives.plane(30, rng=2))
        sim = Simulation(m, 4)
        sim.run(SimParams(), [UniformShrinkage(1.0, jitter=0.05)])
        c = sim._chunks()
        assert c is not None and c.n_chunks > 1 and c.revision == m.revision
        # updated round by round, the state equals a fresh build of the final mesh
        fresh = chunks.Chunks(m, c.size)
        N = m.n_vertices
        assert np.array_equal(c.shared[:N], fresh.shared[:N])
        assert _rows_of(c, N) == _rows_of(fresh, N)
        assert np.array_equal(c.rows[:N], fresh.rows[:N])
        assert np.array_equal(c.touch[: m.n_faces], fresh.touch[: m.n_faces])
        _assert_chunk_order(c, m.face_origin)
        for name in ("cptr", "clo", "chi", "cmix"):
            assert np.array_equal(getattr(c, name), getattr(fresh, name))
        res = sim.result()
        record = np.column_stack([res.crack_roots, res.crack_event])
        records.append((record, res.displacement, sim.n_events))
    assert records[0][2] > 50
    assert np.array_equal(records[0][0], records[1][0])
    assert np.array_equal(records[0][1], records[1][1])  # the displacement (Eq. 15)
