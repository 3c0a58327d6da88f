"""Finishing cracks (§5) and time-lapse frames (Fig. 14)."""

from __future__ import annotations

import numpy as np
import pytest

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, primitives, validate
from sim.finish import find_tips, finish_cracks, material_angle
from sim.timelapse import frames

MUD = [UniformShrinkage(1.0, jitter=0.05)]


@pytest.fixture(scope="module")
def finished():
    pos, faces = primitives.plane(30, rng=4)
    mesh = CrackMesh(pos, faces)
    sim = Simulation(mesh, 4)
    sim.run(SimParams(), MUD)
    before = find_tips(mesh)
    n = finish_cracks(sim, SimParams())
    return mesh, sim, before, n


def test_finishing_ends_every_tip_on_a_crack_or_boundary(finished):
    mesh, sim, before, n = finished
    assert len(before) >= 5, "the run should leave unfinished tips to finish"
    assert n > 0
    after = find_tips(mesh)
    assert len(after) <= 0.05 * len(before)
    validate(mesh)


def test_finishing_events_recorded_after_the_run(finished):
    mesh, sim, _, n = finished
    res = sim.result()
    assert res.n_events == sim.n_events and res.crack_event.max() == sim.n_events


def test_tip_of_a_fresh_crack_has_360_degrees_of_material():
    from sim.crack import CrackPolicy, crack_node

    pos, faces = primitives.plane(8, jitter=0.0)
    m = CrackMesh(pos, faces)
    c = int(np.argmin(np.linalg.norm(m.positions, axis=1)))
    out = crack_node(m, c, np.array([0.0, 1.0, 0.0]), 0.1, 0.8, CrackPolicy(), 1, 0.0)
    for tip in out.new_tips:
        assert material_angle(m, tip) == pytest.approx(360.0)
        assert tip in find_tips(m)
    copies = np.nonzero(m.root == c)[0]
    for v in copies:  # the sides of the crack at its centre: 180° each, not tips
        assert material_angle(m, int(v)) == pytest.approx(180.0, abs=1e-9)
        assert int(v) not in find_tips(m)


def crack_length(res) -> float:
    return float(np.linalg.norm(np.diff(res.positions[res.crack_roots], axis=1), axis=2).sum())


def test_frames_replay_the_network_as_it_stood():
    """Fig. 14 from the record alone: the frame at event k / time t has the crack length
    the live network had right after that event (snapshots taken during the run, so a
    record whose births are wrong — e.g. a crack edge split later taking the splitter's
    birth — fails), and it is the network of the last event by then."""
    pos, faces = primitives.plane(20, rng=2)
    sim = Simulation(CrackMesh(pos, faces), 2)
    live = []   # (event, time, crack length) after every event

    def snapshot(ev):
        live.append((ev.index, ev.time, crack_length(sim.result())))

    sim.run(SimParams(), MUD, snapshot)
    res = sim.result()
    assert len(live) == res.n_events >= 20
    assert res.crack_roots.shape[0] > len(live), "no event added several edges"
    seg = np.linalg.norm(np.diff(res.positions[res.crack_roots], axis=1), axis=2)[:, 0]

    def replayed(f) -> float:
        return float(seg[f.edges].sum())

    for f in frames(res, len(live), by="events"):
        k, t, length = live[f.event - 1]
        assert f.event == k and replayed(f) == pytest.approx(length, rel=1e-12)
    for f in frames(res, 7, by="time"):
        k, t, length = max(s for s in live if s[1] <= f.time)   # the last event by then
        assert f.event == k and replayed(f) == pytest.approx(length, rel=1e-12)
    fr = frames(res, 5)
    assert len(fr) == 5 and fr[-1].edges.all()
    counts = [f.edges.sum() for f in fr]
    assert counts == sorted(counts) and counts[0] < counts[-1]
    with pytest.raises(ValueError, match="n ≥ 1"):
        frames(res, 0)
