"""Local (active-set) relaxation and separation (sim.active) against the global kernels."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from conftest import require
from numpy.testing import assert_allclose, assert_array_equal

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, primitives, relax, separation
from sim.active import PAR_MIN, LocalRelaxation
from sim.constraints import Projectors

MUD = [UniformShrinkage(1.0, jitter=0.05)]


def _bumpy(cells=16, seed=0):
    pos, faces = primitives.plane(cells, rng=seed)
    pos[:, 2] = 0.2 * np.sin(3 * pos[:, 0]) * np.cos(2 * pos[:, 1])
    return CrackMesh(pos, faces)


def _global_steps(m, stress, disp, dt, n, zeroed, P):
    g = np.zeros((m.n_vertices, 3))
    relax.relax_steps(m.faces, m.W, stress, zeroed, m.n_vertices, dt, n, None, g, disp, P)


@pytest.mark.parametrize("bonded, symmetric", [(False, False), (True, False), (False, True)])
def test_tol_zero_steps_equal_global_bit_for_bit(bonded, symmetric):
    """active_tol = 0: every step equals relax.relax_steps exactly (fixed nodes and the
    bonded / mirror projectors of sim.constraints included)."""
    m = _bumpy()
    rng = np.random.default_rng(1)
    m.stress[:] = rng.normal(0.5, 0.3, (m.n_faces, 3))
    fixed = np.zeros(m.n_vertices, bool)
    fixed[:5] = True
    m._flags[:5] |= 2  # FIXED, so the mask and the flags agree
    P = Projectors(bonded, symmetric).update(m)
    ref_s, ref_d = m.stress.copy(), np.zeros((m.n_vertices, 3))
    loc = LocalRelaxation(m, 0.0, 1.0)
    disp = np.zeros((m.n_vertices, 3))
    dt = 0.5 * relax.stable_dt(m.faces, m.W, fixed, m.n_vertices)
    for _ in range(6):
        _global_steps(m, ref_s, ref_d, dt, 1, fixed, P)
        loc.relax(1, dt, fixed, P, disp)
        assert_array_equal(m.stress, ref_s)
        assert_array_equal(disp, ref_d)


def test_tol_zero_sparse_front_equals_global_and_grows_one_ring_per_step():
    """Stress in one face only: the lists path (few candidates, forces gathered per
    node) equals the global steps to rounding, and the front (the candidates) is the
    one-ring halo of the nodes that moved."""
    m = CrackMesh(*primitives.plane(24, rng=2))
    f0 = m.n_faces // 2 + 24
    m.stress[f0] = (1.0, 0.4, 0.2)
    ref = m.stress.copy()
    ref_d = np.zeros((m.n_vertices, 3))
    zeroed = np.zeros(m.n_vertices, bool)
    loc = LocalRelaxation(m, 0.0, 1.0)
    disp = np.zeros((m.n_vertices, 3))
    dt = relax.stable_dt(m.faces, m.W, zeroed, m.n_vertices)
    fronts = []
    for _ in range(4):
        _global_steps(m, ref, ref_d, dt, 1, zeroed, None)
        loc.relax(1, dt, zeroed, None, disp)
        assert_allclose(m.stress, ref, rtol=1e-13, atol=1e-18)
        assert_allclose(disp, ref_d, rtol=1e-13, atol=1e-18)
        assert_array_equal(m.stress == 0, ref == 0)  # the same faces changed
        fronts.append(loc.n_candidates)
        if len(fronts) == 1:  # every ζ fresh: the later (lists) steps mark what they change
            loc.separation(None, -np.inf)
            fresh = loc.zeta_updates
    moved = np.nonzero(np.any(ref_d != 0, axis=1))[0]
    assert fronts[0] < fronts[1] < fronts[2] < fronts[3] < m.n_vertices // 2
    assert moved.size < fronts[-1]
    # the first step tests every node, the next three only the front
    assert loc.node_updates - m.n_vertices < 0.25 * 3 * m.n_vertices
    n = m.n_vertices
    z, lam = np.empty((n, 6)), np.empty(n)
    separation.separation_tensors(m.faces, m.W, m.stress, n, m.kappa, None, m.residual, z, lam,
                                  -np.inf)
    z2, lam2 = loc.separation(None, -np.inf)
    assert_allclose(z2, z, rtol=0, atol=1e-13)
    assert 0 < loc.zeta_updates - fresh < n // 2  # only the front was recomputed


def test_local_separation_equals_global():
    m = _bumpy(20, seed=3)
    rng = np.random.default_rng(4)
    m.stress[:] = rng.standard_normal((m.n_faces, 3))
    m._residual[: m.n_vertices] = 0.05 * rng.standard_normal((m.n_vertices, 6))
    n = m.n_vertices
    for fs in (None, rng.uniform(0.5, 1.5, m.n_faces)):
        for thr in (-np.inf, 0.9):
            z, lam = np.empty((n, 6)), np.empty(n)
            separation.separation_tensors(m.faces, m.W, m.stress, n, m.kappa, fs, m.residual,
                                          z, lam, thr)
            z2, lam2 = LocalRelaxation(m, 0.0, 1.0).separation(fs, thr)
            assert_allclose(z2, z, rtol=0, atol=1e-13)
            assert_allclose(lam2, lam, rtol=0, atol=1e-13)
    loc = LocalRelaxation(m, 0.0, 1.0)
    assert loc.bound(m.fixed) == relax.gershgorin_bound(m.faces, m.W, m.fixed, n)


def _run(tol, cells=20, seed=1, **kw):
    s = Simulation(CrackMesh(*primitives.plane(cells, rng=1)), seed)
    s.run(SimParams(active_tol=tol, **kw), MUD)
    return s, s.result()


@pytest.mark.parametrize("kw", [{}, {"open_boundary": "symmetric"}, {"max_cracks_per_round": 1}])
def test_tol_zero_whole_run_is_the_global_run(kw):
    """Same events, same crack record; stresses equal to rounding (separation sums are
    gathered per node where the global kernel scatters them: ~1e-16 apart)."""
    a, ra = _run(None, **kw)
    b, rb = _run(0.0, **kw)
    assert b._local is not None and a._local is None
    assert a.n_events == b.n_events > 20 and a.n_steps == b.n_steps
    assert_array_equal(ra.crack_roots, rb.crack_roots)
    assert_array_equal(ra.crack_event, rb.crack_event)
    assert_array_equal(ra.faces, rb.faces)
    assert_allclose(rb.stress, ra.stress, rtol=0, atol=1e-9)
    assert_allclose(rb.displacement, ra.displacement, rtol=0, atol=1e-9)


def test_tol_zero_on_the_periodic_tile_is_the_global_run():
    """The flat torus (sim.periodic: no boundary, minimum-image geometry) as well, with
    the cracks finished (§5) through the same local state."""
    from sim import finish_cracks, periodic

    out = []
    for tol in (None, 0.0):
        m = periodic.crack_mesh(periodic.periodic_mesh((1.0, 1.0), 0.06, seed=3), (1.0, 1.0))
        s = Simulation(m, 3)
        p = SimParams(active_tol=tol)
        s.run(p, MUD)
        finish_cracks(s, p)
        out.append((s, s.result()))
    (a, ra), (b, rb) = out
    assert a.n_events == b.n_events > 10
    assert_array_equal(ra.crack_roots, rb.crack_roots)
    assert_allclose(rb.displacement, ra.displacement, rtol=0, atol=1e-9)


def test_equilibrium_goes_quiet():
    """A field already in equilibrium (uniform tension, mirror boundary) activates
    nothing after the first step, at any positive tolerance."""
    m = CrackMesh(*primitives.plane(30, rng=5))
    s = Simulation(m, 1)
    s.run(SimParams(toughness=2.0, active_tol=1e-6, open_boundary="symmetric",
                    relax_time_initial=5.0), [UniformShrinkage(1.0)])
    loc = s._local
    steps = s.n_steps
    assert steps > 10 and loc.n_candidates == 0
    assert loc.node_updates <= 2 * m.n_vertices  # the first step, and its halo


def test_crack_insertion_wakes_its_neighbourhood():
    """After the field has gone quiet, a crack seeds the active set: the nodes around it
    move (and nothing far away does)."""
    from sim.crack import crack_node

    m = CrackMesh(*primitives.plane(30, rng=5))
    s = Simulation(m, 1)
    p = SimParams(toughness=2.0, active_tol=1e-3, open_boundary="symmetric",
                  relax_time_initial=3.0)
    s.run(p, [UniformShrinkage(1.0)])
    assert s._local.n_candidates == 0
    v = int(np.argmin(np.linalg.norm(m.positions, axis=1)))
    before = m.displacement.copy()
    assert crack_node(m, v, np.array([1.0, 0.0, 0.0]), 0.0, 0.0, p.policy, 1, s.time) is not None
    m.update_geometry()
    s.relax(5, s._dt0, False)
    moved = np.linalg.norm(m.displacement[: before.shape[0]] - before, axis=1) > 0
    far = np.linalg.norm(m.positions[: before.shape[0]], axis=1) > 0.3
    assert moved.sum() >= 6 and not np.any(moved & far)


def test_stress_rate_runs_global():
    s = Simulation(CrackMesh(*primitives.plane(12, rng=1)), 1)
    s.run(SimParams(active_tol=0.01, max_events=5), [UniformShrinkage(0.0, rate=1.0)])
    assert s._local is None
    s = Simulation(CrackMesh(*primitives.plane(12, rng=1)), 1)  # the substrate anchor too
    s.run(SimParams(active_tol=0.01, max_events=5, bonded=True, bond_length=3.0), MUD)
    assert s._local is None


def test_deterministic_and_identical_across_thread_counts():
    """Big enough for the parallel loops (> PAR_MIN nodes): 1 and 2 threads agree."""
    many = require(numba.config.NUMBA_NUM_THREADS >= 2 and numba.config.NUMBA_NUM_THREADS,
                   "numba has one thread here (NUMBA_NUM_THREADS=1 or one core): nothing "
                   "to compare")
    cells = int(np.ceil(np.sqrt(PAR_MIN))) + 2
    before = numba.get_num_threads()
    out = []
    try:
        for threads in (1, many, 1):
            numba.set_num_threads(threads)
            _, r = _run(0.01, cells=cells, seed=2, max_events=150)
            out.append(r)
    finally:
        numba.set_num_threads(before)
    for r in out[1:]:
        assert_array_equal(r.crack_roots, out[0].crack_roots)
        assert_array_equal(r.stress, out[0].stress)
        assert_array_equal(r.displacement, out[0].displacement)


def test_local_statistics_match_global_pooled_over_seeds():
    """active_tol = 0.01 against the global kernels on ~5k triangles, three seeds
    pooled: crack length and events within a few per cent (tools/compare_modes.py
    measures the full issue-13 comparison at 19,602 and 304,200 triangles).  One thread:
    the results do not depend on it (tested above) and it is faster on a shared machine."""
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        glob = [_run(None, cells=50, seed=s, alpha=0.85, toughness=0.95) for s in (1, 2, 3)]
        loc = [_run(0.01, cells=50, seed=s, alpha=0.85, toughness=0.95) for s in (1, 2, 3)]
    finally:
        numba.set_num_threads(before)
    length = lambda runs: sum(r.crack_length() for _, r in runs)  # noqa: E731
    events = lambda runs: sum(s.n_events for s, _ in runs)  # noqa: E731
    assert abs(length(loc) / length(glob) - 1) < 0.05
    assert abs(events(loc) / events(glob) - 1) < 0.05


def test_active_tol_validated():
    with pytest.raises(ValueError, match="active_tol"):
        SimParams(active_tol=-0.1)
    with pytest.raises(ValueError, match="active_tol"):
        SimParams(active_tol=float("nan"))
