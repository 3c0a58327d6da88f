"""The Chebyshev (RKC) integrator of the relaxation flow (sim.chebyshev)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, primitives, relax
from sim.chebyshev import (DAMPING, EULER_MAX, MAX_STAGES, RKC_GAIN, ChebyshevRelaxation, coefficients,
                           _chebyshev_values, plan, stability_bound)
from sim.constraints import Projectors


def _scalar_step(s: int, eps: float, z: float) -> float:
    """One RKC step of y' = λy from y = 1 with hλ = z, by the stage recurrence."""
    mu, nu, mt, _ = coefficients(s, eps)
    ys = [1.0, 1.0 + mt[1] * z]
    for j in range(2, s + 1):
        ys.append(mu[j] * ys[-1] + nu[j] * ys[-2] + mt[j] * z * ys[-1])
    return ys[-1]


@given(st.integers(2, MAX_STAGES), st.floats(0.05, 16.0))
@settings(max_examples=60, deadline=None)
def test_stability_polynomial(s, eps):
    """R(z) = T_s(ω₀ + ω₁z)/T_s(ω₀): first order at 0, |R| ≤ 1 on [−β, 0], every mode where
    ω₀ + ω₁z ∈ [−1, 1] damped to 1/T_s(ω₀), and unstable where |T_s| exceeds T_s(ω₀)."""
    beta = stability_bound(s, eps)
    h = 1e-4
    r0, rp, rm = (_scalar_step(s, eps, z) for z in (0.0, h, -h))
    assert r0 == pytest.approx(1.0, abs=1e-12)
    assert (rp - rm) / (2 * h) == pytest.approx(1.0, abs=1e-6)
    zs = np.linspace(-beta, 0.0, 401)
    r = np.array([_scalar_step(s, eps, z) for z in zs])
    assert np.all(np.abs(r) <= 1.0 + 1e-9)
    w0, w1, t = _chebyshev_values(s, eps)
    far = zs <= -(w0 - 1.0) / w1
    assert np.all(np.abs(r[far]) <= 1.0 / t[s] + 1e-9)
    assert abs(_scalar_step(s, eps, -2.02 * w0 / w1)) > 1.0
    if eps <= 1.0 and s >= 3:
        assert beta > 2.0 * s  # more range per evaluation than Euler


@given(st.integers(1, 5000))
@settings(max_examples=60, deadline=None)
def test_plan_covers_the_interval(n):
    steps = plan(n)
    assert sum(f for f, _ in steps) == pytest.approx(1.0)
    stages = sum(s for _, s in steps)
    assert stages <= n  # never more evaluations than Euler
    if stages < n:
        assert stages + len(steps) <= RKC_GAIN * n  # and RKC only where it saves work
    for frac, s in steps:
        need = 2.0 * n * frac  # h λ_max with the Euler step at 2
        assert (s == 1 and need <= 2.0 + 1e-9) or stability_bound(s) >= need - 1e-9
        assert s <= MAX_STAGES
    if n > 100:
        assert stages < 0.25 * n  # ~√n evaluations


def _patch(cells=14, seed=3):
    m = CrackMesh(*primitives.plane(cells, rng=seed))
    rng = np.random.default_rng(seed)
    m.stress[:] = rng.normal(size=(m.n_faces, 3)) * 0.2 + np.array([1.0, 0.6, 0.1])
    return m


@pytest.mark.parametrize("kind", ["free", "fixed", "bonded", "anchor", "rate"])
def test_short_intervals_are_euler(kind):
    """Intervals of ≤ EULER_MAX steps are forward Euler: equal to relax.relax_steps to
    rounding, with fixed nodes, projectors, the substrate anchor and a stress rate."""
    m = _patch()
    N, M = m.n_vertices, m.n_faces
    fixed = np.zeros(N, bool)
    proj, anchor, rate = None, 0.0, None
    if kind == "fixed":
        fixed[: N // 5] = True
    if kind == "bonded":  # a curved sheet: the tangent-plane projectors matter
        pos, faces = primitives.plane(14, rng=3)
        pos[:, 2] = 0.3 * np.sin(3 * pos[:, 0])
        m = CrackMesh(pos, faces)
        m.stress[:] = _patch().stress
        proj = Projectors(True, False).update(m)
    if kind == "anchor":
        anchor = 0.3
    if kind == "rate":
        rate = np.tile([0.2, 0.1, 0.0], (M, 1))
    dt = relax.stable_dt(m.faces, m.W, fixed, N, 0.9)
    s0 = m.stress.copy()
    d0 = np.random.default_rng(1).normal(size=(N, 3)) * 0.01
    a, da = s0.copy(), d0.copy()
    relax.relax_steps(m.faces, m.W, a, fixed, N, dt, EULER_MAX, rate, np.zeros((N, 3)), da,
                      proj, anchor)
    db = d0.copy()
    c = ChebyshevRelaxation(m)
    assert c.relax(EULER_MAX, dt, fixed, proj, db, rate, anchor) == EULER_MAX
    np.testing.assert_allclose(m.stress, a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(db, da, rtol=0, atol=1e-12)


def test_long_interval_follows_the_flow():
    """Over a long interval RKC reaches the state of the exact flow (Euler at a tenth of
    the step) in the slow modes — the elastic energy and the mean displacement — with a
    fraction of the evaluations, and never raises the energy."""
    m = _patch(20)
    N = m.n_vertices
    dt = relax.stable_dt(m.faces, m.W, m.fixed, N, 0.9)
    n = 200
    ref, dref = m.stress.copy(), np.zeros((N, 3))
    relax.relax_steps(m.faces, m.W, ref, m.fixed, N, dt / 10, 10 * n, None, np.zeros((N, 3)), dref)
    e0 = relax.elastic_energy(m.stress, m.area)
    disp = np.zeros((N, 3))
    c = ChebyshevRelaxation(m)
    evals = c.relax(n, dt, m.fixed, None, disp, None, 0.0)
    assert evals < n / 6
    e, e_ref = relax.elastic_energy(m.stress, m.area), relax.elastic_energy(ref, m.area)
    assert e < e0
    assert abs(e - e_ref) < 0.05 * (e0 - e_ref)
    # the displacement field (smooth: the boundary's relief) agrees to first order over one
    # long step (7 % measured; the ε = 0.5 polynomial, weakly damped, was 23 % off)
    assert np.linalg.norm(disp - dref) < 0.10 * np.linalg.norm(dref)


def test_constant_rate_on_a_held_patch_is_exact():
    """Every node fixed: the flow is dσ/dt = r exactly and RKC is consistent: σ + T r."""
    m = _patch(8)
    N, M = m.n_vertices, m.n_faces
    fixed = np.ones(N, bool)
    rate = np.tile([0.3, -0.1, 0.05], (M, 1))
    s0 = m.stress.copy()
    c = ChebyshevRelaxation(m)
    c.relax(60, 0.1, fixed, None, np.zeros((N, 3)), rate, 0.0)
    np.testing.assert_allclose(m.stress, s0 + 6.0 * rate, rtol=0, atol=1e-9)


MUD = [UniformShrinkage(1.0, jitter=0.05)]


def _run(integrator, seed, cells=50):
    sim = Simulation(CrackMesh(*primitives.plane(cells, rng=1)), seed)
    sim.run(SimParams(alpha=0.85, toughness=0.95, integrator=integrator), MUD)
    return sim, sim.result()


def test_whole_runs_statistically_equal_to_euler():
    """The issue-13 mud setup on ~5k triangles, three seeds pooled: crack length and events
    of the RKC loop within a few per cent of the Euler loop's, the same simulated time and
    Euler step count, and far fewer force evaluations (tools/compare_modes.py measures the
    full comparison at 19,602 and 304,200 triangles)."""
    eul = [_run("euler", s) for s in (1, 2, 3)]
    rkc = [_run("chebyshev", s) for s in (1, 2, 3)]
    length = lambda runs: sum(r.crack_length() for _, r in runs)  # noqa: E731
    events = lambda runs: sum(s.n_events for s, _ in runs)  # noqa: E731
    assert abs(length(rkc) / length(eul) - 1) < 0.05
    assert abs(events(rkc) / events(eul) - 1) < 0.05
    for (se, _), (sr, _) in zip(eul, rkc):
        assert se.n_evaluations == se.n_steps
        assert sr.n_evaluations < sr.n_steps  # (short rounds here: 10–15 % fewer)
        assert sr._dt0 == se._dt0  # the same Euler step books the same simulated time


def test_rkc_runs_are_deterministic_and_keep_the_mesh_valid():
    from sim.invariants import validate
    a = _run("chebyshev", 4, cells=24)[1]
    sim, b = _run("chebyshev", 4, cells=24)
    np.testing.assert_array_equal(a.stress, b.stress)
    np.testing.assert_array_equal(a.crack_roots, b.crack_roots)
    validate(sim.mesh)


def test_integrator_validated():
    with pytest.raises(ValueError, match="integrator"):
        SimParams(integrator="rk4")
    with pytest.raises(ValueError, match="damping"):
        SimParams(damping=0.0)


def test_auto_integrator_is_euler_below_the_threshold_and_rkc_from_it(monkeypatch):
    """``integrator = "auto"`` (the default) runs the Euler loop itself on meshes under
    ``AUTO_CHEBYSHEV_FACES`` (every preset's default tier: the same crack record bit for
    bit) and the RKC loop from that size on (the same record as ``"chebyshev"``)."""
    import importlib
    simulate = importlib.import_module("sim.simulate")  # (the package exports the function)
    assert SimParams().integrator == "auto"
    assert simulate.resolve_integrator("auto", simulate.AUTO_CHEBYSHEV_FACES - 1) == "euler"
    assert simulate.resolve_integrator("auto", simulate.AUTO_CHEBYSHEV_FACES) == "chebyshev"
    assert simulate.resolve_integrator("euler", 10**9) == "euler"
    cells = 50  # 5,000 faces: some rounds long enough for RKC steps
    small = {k: _run(k, 5, cells)[0] for k in ("auto", "euler")}
    assert small["auto"].n_evaluations == small["auto"].n_steps
    np.testing.assert_array_equal(small["auto"].result().crack_roots,
                                  small["euler"].result().crack_roots)
    monkeypatch.setattr(simulate, "AUTO_CHEBYSHEV_FACES", 4000)
    big = {k: _run(k, 5, cells) for k in ("auto", "chebyshev")}
    assert big["auto"][0].n_evaluations < big["auto"][0].n_steps
    np.testing.assert_array_equal(big["auto"][1].crack_roots, big["chebyshev"][1].crack_roots)
    np.testing.assert_array_equal(big["auto"][1].stress, big["chebyshev"][1].stress)
