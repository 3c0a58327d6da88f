"""Constraints on the virtual displacement (sim.constraints): bonded layers and symmetric
open boundaries, as projectors of Eq. 4's force."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from sim import CrackMesh, SimParams, Simulation, UniformShrinkage, primitives, relax
from sim.constraints import Projectors
from sim.isomesh import isotropic_mesh
from sim.post import vertex_normals


def relaxed(mesh: CrackMesh, proj, steps=20, zeroed=None):
    """Uniform tension 1, ``steps`` relaxation steps; returns (stress, displacement)."""
    fixed = mesh.fixed if zeroed is None else zeroed
    mesh.stress[:] = 0.0
    mesh.stress[:, :2] = 1.0
    g = np.zeros((mesh.n_vertices, 3))
    disp = np.zeros((mesh.n_vertices, 3))
    dt = relax.stable_dt(mesh.faces, mesh.W, fixed, mesh.n_vertices)
    relax.relax_steps(mesh.faces, mesh.W, mesh.stress, fixed, mesh.n_vertices, dt, steps,
                      None, g, disp, proj)
    return mesh.stress.copy(), disp


def test_bonded_layer_cannot_relax_hoop_tension_by_moving_off_the_surface():
    """A free membrane (the paper) relaxes uniform tension on a sphere by shrinking it
    inward; a bonded layer moves only within the surface, so the tension stays."""
    mesh = CrackMesh(*primitives.icosphere(3))
    s_free, d_free = relaxed(mesh, None)
    s_bond, d_bond = relaxed(mesh, Projectors(True, False).update(mesh))
    n = vertex_normals(mesh.positions, mesh.faces)
    assert np.abs(np.einsum("ij,ij->i", d_bond, n)).max() < 1e-12  # no motion along ν
    assert np.einsum("ij,ij->i", d_free, n).mean() < -1e-3  # the free sphere shrinks
    assert 1.0 - s_free[:, 0].mean() > 20 * (1.0 - s_bond[:, 0].mean())


def test_bonded_changes_nothing_on_a_plane():
    mesh = CrackMesh(*primitives.plane(8, rng=1))
    s_free, d_free = relaxed(mesh, None)
    s_bond, d_bond = relaxed(mesh, Projectors(True, False).update(mesh))
    assert_allclose(s_bond, s_free, atol=1e-12)
    assert_allclose(d_bond, d_free, atol=1e-12)


def test_symmetric_boundary_holds_a_uniformly_stretched_tile_in_equilibrium():
    """A mirror plane carries the field's tension: an uncracked tile under uniform tension
    does not move at all, where free edges relax (and corners are held both ways)."""
    P = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0.0]])
    S = isotropic_mesh(P, np.array([[0, 1, 2], [0, 2, 3]]), 0.1)
    mesh = CrackMesh(S.positions, S.faces)
    s_free, _ = relaxed(mesh, None)
    s_sym, d_sym = relaxed(mesh, Projectors(False, True).update(mesh))
    assert np.abs(s_free - [1, 1, 0]).max() > 0.1
    assert np.abs(s_sym - [1, 1, 0]).max() < 1e-12
    assert np.abs(d_sym).max() < 1e-12


def test_symmetric_boundary_nodes_slide_along_it_but_not_across():
    P = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0.0]])
    S = isotropic_mesh(P, np.array([[0, 1, 2], [0, 2, 3]]), 0.1)
    mesh = CrackMesh(S.positions, S.faces)
    proj = Projectors(False, True).update(mesh)
    rng = np.random.default_rng(1)
    mesh.stress[:] = rng.standard_normal(mesh.stress.shape)  # any stress: forces everywhere
    g = np.zeros((mesh.n_vertices, 3))
    disp = np.zeros((mesh.n_vertices, 3))
    relax.relax_steps(mesh.faces, mesh.W, mesh.stress, mesh.fixed, mesh.n_vertices, 0.01, 1,
                      None, g, disp, proj)
    x, y = mesh.positions[:, 0], mesh.positions[:, 1]
    on_x = np.isclose(np.abs(x), 0.5) & ~np.isclose(np.abs(y), 0.5)
    on_y = np.isclose(np.abs(y), 0.5) & ~np.isclose(np.abs(x), 0.5)
    corner = np.isclose(np.abs(x), 0.5) & np.isclose(np.abs(y), 0.5)
    assert np.abs(disp[on_x, 0]).max() < 1e-15 and np.abs(disp[on_x, 1]).min() > 0
    assert np.abs(disp[on_y, 1]).max() < 1e-15 and np.abs(disp[on_y, 0]).min() > 0
    assert np.abs(disp[corner]).max() < 1e-15
    inside = ~(on_x | on_y | corner)
    assert np.abs(disp[inside, :2]).min() > 0


def test_projectors_follow_the_cracks():
    """After a cracking run the cached projectors equal a fresh computation."""
    mesh = CrackMesh(*primitives.cylinder(24, 12, rng=2))
    sim = Simulation(mesh, 2)
    sim.run(SimParams(bonded=True, open_boundary="symmetric"), [UniformShrinkage(1.0, jitter=0.05)])
    assert mesh.n_crack_edges > 20
    cached = sim._projectors.update(mesh)
    fresh = Projectors(True, True).update(mesh)
    assert_allclose(cached, fresh, atol=1e-14)


def test_open_boundary_must_be_known():
    with pytest.raises(ValueError, match="open_boundary"):
        SimParams(open_boundary="periodic")


def test_fixed_base_held_along_moves_only_across_it():
    """fixed_hold = "along": a fixed base node may move across the base (up the wall)
    but not along it — the base keeps the length of the layer's edge."""
    pos, faces = primitives.isotropic_cylinder(0.08)
    base = np.isclose(pos[:, 2], 0.0)
    mesh = CrackMesh(pos, faces, fixed=base)
    sim = Simulation(mesh, 1)
    sim.run(SimParams(bonded=True, fixed_hold="along", max_events=0),
            [UniformShrinkage(1.0)])
    proj = sim._projectors.update(mesh)
    _, disp = relaxed(mesh, proj, zeroed=sim._zeroed())
    hoop = np.column_stack([-pos[:, 1], pos[:, 0], np.zeros(len(pos))]) / 0.3
    assert np.abs(np.einsum("ij,ij->i", disp[base], hoop[base])).max() < 1e-12
    assert np.abs(disp[base, 2]).min() > 1e-6  # the free direction: up the wall
    assert not sim._zeroed().any()  # fixed nodes are held by their projectors instead
    sim.run(SimParams(max_events=0), [UniformShrinkage(1.0)])
    assert sim._zeroed()[base].all()  # the paper's fixed nodes (fixed_hold = "all")


def _edge_profile(bond_length, time, h=0.03):
    """σ_xx (world) of an uncracked bonded unit tile under tension 1 after ``time`` of
    relaxation, its left edge free: (distances of 0.03-wide bins from it, means, the
    mesh's mean edge length)."""
    pos, faces = primitives.isotropic_plane(h, 1.0)
    params = SimParams(toughness=1e9, bonded=True, bond_length=bond_length,
                       relax_time_initial=time, max_events=0)
    mesh = CrackMesh(pos, faces)
    sim = Simulation(mesh, 1)
    sim.run(params, [UniformShrinkage(1.0)])
    r = sim.result()
    sxx = np.einsum("fa,fab,fb->f", r.frames[:, 0], r.stress, r.frames[:, 0])
    c = r.positions[r.faces].mean(axis=1)
    x, mid = c[:, 0] + 0.5, np.abs(c[:, 1]) < 0.3
    xs = np.arange(0.015, 0.5, 0.03)
    return xs, np.array([sxx[mid & (np.abs(x - a) < 0.015)].mean() for a in xs]), \
        mesh.mean_edge_length


def test_bond_length_confines_an_edges_relief_to_the_shear_lag_length():
    """Without a substrate a free edge's relief keeps spreading into the layer; with
    ``bond_length`` ℓ (edge lengths) it settles to σ₀(1 − e^{−x/ℓ'}), ℓ' ≈ 0.86 ℓh, at any
    time."""
    xs, free, _ = _edge_profile(None, 300.0)
    assert free[-1] < 0.6  # the middle of the tile has lost much of its stress
    _, a, h = _edge_profile(4.0, 300.0)
    _, b, _ = _edge_profile(4.0, 600.0)
    ell = 4.0 * h
    assert_allclose(a, b, atol=0.01)  # steady: time no longer spreads the relief
    assert a[0] < 0.5 and a[-1] > 0.97
    y = 1.0 - a / a[-3:].mean()
    ok = (y > 0.05) & (y < 0.6)
    fitted = -1.0 / np.polyfit(xs[ok], np.log(y[ok]), 1)[0]
    assert 0.7 * ell < fitted < 1.0 * ell, fitted


def test_bond_length_needs_a_bonded_layer():
    with pytest.raises(ValueError, match="bond_length"):
        SimParams(bond_length=4.0)
