"""The simulation loop end to end (Iben & O'Brien 2009, §3.1, §4.3)."""

from __future__ import annotations

import numpy as np
import pytest

from sim import (CrackMesh, SimParams, Simulation, UniformShrinkage, primitives, simulate,
                 validate)

MUD = [UniformShrinkage(1.0, jitter=0.05)]


def run(cells=24, seed=1, **kw):
    pos, faces = primitives.plane(cells, rng=seed)
    mesh = CrackMesh(pos, faces)
    return mesh, simulate(mesh, SimParams(**kw), MUD, seed=seed)


def crack_components(res) -> list[float]:
    """Lengths of the connected components of the crack-edge graph (by root vertex)."""
    roots = res.crack_roots
    parent = {int(v): int(v) for v in roots.ravel()}

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for a, b in roots:
        ra, rb = find(int(a)), find(int(b))
        if ra != rb:
            parent[ra] = rb
    seg = res.crack_segments()
    ln = np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1)
    comp: dict[int, float] = {}
    for (a, _), L in zip(roots, ln):
        comp[find(int(a))] = comp.get(find(int(a)), 0.0) + L
    return sorted(comp.values(), reverse=True)


def cell_count(res) -> int:
    """Connected regions of faces across non-crack edges (crack-bounded cells)."""
    faces = res.faces
    M = len(faces)
    parent = np.arange(M)

    def find(x):
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    edge_owner: dict[tuple[int, int], int] = {}
    for f, tri in enumerate(faces):
        for k in range(3):
            e = tuple(sorted((int(tri[k]), int(tri[(k + 1) % 3]))))
            if e in edge_owner:
                ra, rb = find(edge_owner[e]), find(f)
                parent[ra] = rb
            else:
                edge_owner[e] = f
    return len({find(f) for f in range(M)})


def test_uniform_shrinkage_makes_a_connected_network_and_stops():
    """Mud (Fig. 11): a connected crack network that divides the plane into cells, and the
    run ends by itself once the stress is relieved."""
    mesh, res = run(cells=30)
    validate(mesh)
    assert res.stop_reason == "relaxed"
    assert res.n_events > 50
    comps = crack_components(res)
    assert comps[0] > 0.6 * sum(comps), "cracks should join into one network"
    assert cell_count(res) >= 6
    # after the run no node exceeds τ
    sim = Simulation(mesh)
    _, lam = sim.separation()
    assert lam.max() <= SimParams().toughness


def test_lower_toughness_gives_more_cracks():
    _, hi = run(toughness=0.95)
    _, lo = run(toughness=0.5)
    assert lo.crack_length() > 1.2 * hi.crack_length()


def test_no_cracks_below_toughness():
    """Stress everywhere below τ: nothing cracks (v⁺ = c for isotropic tension c)."""
    pos, faces = primitives.plane(12)
    res = simulate(CrackMesh(pos, faces), SimParams(toughness=1.02), [UniformShrinkage(1.0)])
    assert res.n_events == 0 and res.stop_reason == "relaxed"


def test_same_seed_identical_results_and_seed_matters():
    _, a = run(seed=3)
    _, b = run(seed=3)
    for name in ("positions", "faces", "crack_roots", "crack_event", "crack_time", "stress",
                 "corner_bary", "vertex_root"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    pos, faces = primitives.plane(24, rng=3)
    c = simulate(CrackMesh(pos, faces), SimParams(), MUD, seed=4)  # same mesh, other seed
    assert not np.array_equal(a.crack_roots, c.crack_roots)


def test_invariants_after_every_event():
    """validate() after each event of a real run (the callback sees the live mesh)."""
    pos, faces = primitives.plane(14, rng=2)
    mesh = CrackMesh(pos, faces)
    seen = []

    def check(ev):
        validate(mesh)
        seen.append(ev)

    res = simulate(mesh, SimParams(), MUD, seed=2, on_event=check)
    assert len(seen) == res.n_events > 10
    assert [e.index for e in seen] == list(range(1, res.n_events + 1))
    times = [e.time for e in seen]
    assert times == sorted(times)
    for e in seen:  # each event's edges are recorded with its birth event and time
        assert np.all(res.crack_event[list(e.edges)] == e.index)
        assert np.allclose(res.crack_time[list(e.edges)], e.time)


@pytest.mark.parametrize("limit, reason", [({"max_events": 7}, "max_events"),
                                           ({"max_relax_steps": 5}, "max_relax_steps"),
                                           ({"time_budget_s": 1e-9}, "time_budget")])
def test_stop_conditions(limit, reason):
    _, res = run(cells=16, **limit)
    assert res.stop_reason == reason
    if "max_events" in limit:
        assert res.n_events == 7
    if "max_relax_steps" in limit:
        assert res.n_relax_steps <= 5


def test_stress_rate_keeps_cracking_until_a_limit():
    """Glaze (Figs. 5–6): no initial stress, tension added over time; cracks appear once it
    exceeds τ, and the run goes on until a limit stops it."""
    pos, faces = primitives.plane(16)
    res = simulate(CrackMesh(pos, faces), SimParams(max_events=40),
                   [UniformShrinkage(initial=0.0, rate=0.5)])
    assert res.stop_reason == "max_events" and res.n_events == 40
    assert res.crack_time.min() > 0.95 / 0.5 * 0.9  # nothing before the tension reaches τ


def test_rounds_bias_against_the_paper_loop_is_the_documented_one():
    """The multi-crack rounds against the paper's one-crack-per-evaluation loop (§3.1) on
    the same planes and seeds, pooled over 12 seeds at 1,900 triangles: the rounds make
    more cracks, by the amount the README's parameter table and docs/simulation.md state
    (measured +18.6 % crack length, +15.0 % events, +17.5 % cells), ± 7 points; and
    ``round_band = 0.85`` is nearly unbiased (+3.3 %, +0.1 %, −5.3 %)."""
    def means(**kw):
        runs = [run(cells=30, seed=s, **kw)[1] for s in range(1, 13)]
        return np.mean([(r.crack_length(), r.n_events, cell_count(r)) for r in runs], axis=0)

    paper = means(max_cracks_per_round=1)
    length, events, cells = means() / paper
    assert 1.11 <= length <= 1.26 and 1.08 <= events <= 1.22, (length, events)
    assert 1.05 <= cells <= 1.30, cells
    narrow = means(round_band=0.85) / paper
    assert np.all(np.abs(narrow - 1) <= [0.08, 0.08, 0.12]), narrow


def test_alpha_above_one_rejected():
    with pytest.raises(ValueError, match="alpha"):
        SimParams(alpha=1.2)
    with pytest.raises(ValueError, match="toughness"):
        SimParams(toughness=-1.0)


@pytest.mark.parametrize("bad, match", [
    (lambda p, f: (p[:, :2], f), "positions"),
    (lambda p, f: (np.where(np.arange(len(p))[:, None] == 0, np.nan, p), f), "finite"),
    (lambda p, f: (p, f[:, ::-1][:1].tolist() + f[1:].tolist()), "orientation"),
    (lambda p, f: (p, np.vstack([f, [[0, 1, 1]]])), "non-degenerate"),
    (lambda p, f: (p, f + len(p)), "indices"),
])
def test_bad_mesh_input_rejected(bad, match):
    p, f = primitives.plane(3)
    with pytest.raises(ValueError, match=match):
        CrackMesh(*bad(p, f))


def test_non_manifold_edge_rejected():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1.0]])
    faces = np.array([[0, 1, 2], [1, 0, 3], [0, 1, 4]])
    with pytest.raises(ValueError, match="manifold|orientation"):
        CrackMesh(pos, faces)


def test_multiple_passes_record_pass_index():
    pos, faces = primitives.plane(16, rng=5)
    mesh = CrackMesh(pos, faces)
    sim = Simulation(mesh, seed=5)
    sim.run(SimParams(max_events=10), MUD)
    sim.run(SimParams(max_events=10), MUD)
    res = sim.result()
    assert set(res.crack_pass.tolist()) == {0, 1}
    assert np.all(np.diff(res.crack_event[np.argsort(res.crack_event, kind="stable")]) >= 0)
    validate(mesh)


def test_a_rate_driven_pass_stops_when_nothing_can_crack():
    """A stress rate on a tiny plane shatters it until no node's fan can be split; the
    loop then stops ("stalled", after the rate has added STALL_TAUS × τ with no event)
    instead of idling until max_relax_steps (it did: a 300-triangle glaze tile never
    finished)."""
    sim = Simulation(CrackMesh(*primitives.plane(3, rng=1)), 1)
    reason = sim.run(SimParams(max_relax_steps=20_000), [UniformShrinkage(0.0, rate=1.0)])
    assert reason == "stalled" and sim.n_events > 10
    assert sim.n_steps < 2_000
