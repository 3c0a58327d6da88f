"""The paper's qualitative claims, measured (Iben & O'Brien 2009, §4.1–§4.3, Figs. 2–12)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pytest

from sim import CrackMesh, SimParams, UniformShrinkage, primitives, simulate, validate
from sim.fields import CurvatureScale, Directional, Impact, Masked, Rings


def directions(res):
    """(E, 2, 3) segments, (E, 3) unit directions, (E,) lengths of the crack edges."""
    s = res.crack_segments()
    d = s[:, 1] - s[:, 0]
    L = np.linalg.norm(d, axis=1)
    return s, d / L[:, None], L


def angle_to(d: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Unsigned angle (degrees, 0–90) between line directions d and ref (E, 3)."""
    ref = ref / np.linalg.norm(ref, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.abs(np.sum(d * ref, axis=1)), 0.0, 1.0)))


def crack_chains(res) -> list[list[int]]:
    """Crack paths between junctions, tips and boundary ends (root vertex ids)."""
    adj = defaultdict(list)
    for a, b in res.crack_roots:
        adj[int(a)].append(int(b))
        adj[int(b)].append(int(a))
    seen, out = set(), []
    for v in sorted(adj):
        if len(adj[v]) == 2:
            continue
        for w in adj[v]:
            if (v, w) in seen:
                continue
            path = [v, w]
            seen |= {(v, w), (w, v)}
            while len(adj[path[-1]]) == 2:
                a, b = adj[path[-1]]
                nxt = a if a != path[-2] else b
                seen |= {(path[-1], nxt), (nxt, path[-1])}
                path.append(nxt)
            out.append(path)
    return out


def plane_mesh(cells=40, seed=1, **kw):
    pos, faces = primitives.plane(cells, rng=seed)
    return CrackMesh(pos, faces, **kw)


def test_wood_cracks_run_along_the_grain():
    """Fig. 7: stress perpendicular to the grain (Eq. 10) → cracks along the grain."""
    grain = np.array([0.0, 1.0, 0.0])
    field = Directional.across_grain(grain=grain, normal=(0, 0, 1), magnitude=1.0)
    res = simulate(plane_mesh(), SimParams(toughness=1.0), [field], seed=1)
    _, d, L = directions(res)
    assert res.n_events > 50
    within = L[angle_to(d, np.tile(grain, (len(d), 1))) < 20].sum() / L.sum()
    assert within > 0.8


def test_ring_stress_gives_radial_cracks():
    """Fig. 8: stress along circles around the log's centre → cracks along the radius."""
    res = simulate(plane_mesh(), SimParams(toughness=1.0),
                   [Rings(center=(0, 0, 0), axis=(0, 0, 1), magnitude=1.0)], seed=1)
    s, d, L = directions(res)
    radial = s.mean(axis=1) * [1, 1, 0]
    assert res.n_events > 50
    assert L[angle_to(d, radial) < 20].sum() / L.sum() > 0.8


def test_impact_radial_cracks_before_concentric():
    """Fig. 3, §4.2.2: the concentric stress is 1.25× larger, so the first cracks are
    radial and concentric cracks come later."""
    res = simulate(plane_mesh(), SimParams(toughness=1.5),
                   [Impact(point=(0, 0, 0), radius=0.4, magnitude=1.0)], seed=1)
    s, d, L = directions(res)
    ang = angle_to(d, s.mean(axis=1))
    ev = res.crack_event
    early, late = ev <= np.quantile(ev, 0.3), ev > np.quantile(ev, 0.7)
    radial_early = L[early & (ang < 30)].sum() / L[early].sum()
    conc_early = L[early & (ang > 60)].sum() / L[early].sum()
    conc_late = L[late & (ang > 60)].sum() / L[late].sum()
    assert radial_early > 0.8
    assert conc_late > 0.3 and conc_late > conc_early + 0.25


def test_cracks_meet_a_fixed_boundary_at_right_angles():
    """§4.1, Fig. 5: a glaze fixed at the base of a cup — cracks that reach the fixed base
    meet it close to perpendicular more often than not (and reach it more often than
    they reach the same boundary left free)."""
    stats = {}
    for fixed in (True, False):
        angles = []
        for seed in (1, 2):
            pos, faces = primitives.cylinder(64, 48, rng=seed)
            mesh = CrackMesh(pos, faces, fixed=(pos[:, 2] < 1e-9) if fixed else None)
            res = simulate(mesh, SimParams(), [UniformShrinkage(1.0, jitter=0.05)], seed=seed)
            P = res.positions
            for path in crack_chains(res):
                for ends in (path, path[::-1]):
                    if P[ends[-1], 2] < 1e-9:  # this crack ends on the base
                        k = min(3, len(ends) - 1)
                        d = P[ends[-1]] - P[ends[-1 - k]]
                        angles.append(np.degrees(np.arccos(min(1.0, abs(d[2]) / np.linalg.norm(d)))))
        stats[fixed] = np.array(angles)
    fixed_angles = stats[True]
    assert fixed_angles.size >= 10
    assert np.mean(fixed_angles < 30) > 0.6, "cracks should meet the fixed base perpendicularly"
    assert fixed_angles.size > stats[False].size


def _windowed_path_chord(res, k=4) -> float:
    """Mean path length / chord over every run of k consecutive crack edges."""
    P = res.positions
    vals = []
    for path in crack_chains(res):
        pts = P[path]
        L = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        for i in range(len(path) - k):
            chord = np.linalg.norm(pts[i + k] - pts[i])
            if chord > 0:
                vals.append(L[i:i + k].sum() / chord)
    return float(np.mean(vals))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_higher_alpha_gives_straighter_cracks(seed):
    """Eq. 14, Figs. 11–12: α = 0.85 propagates cracks straighter than α = 0.5 (lower
    path/chord ratio), on the same input and seed."""
    ratio = {}
    for alpha in (0.5, 0.85):
        res = simulate(plane_mesh(seed=seed), SimParams(alpha=alpha, toughness=0.8),
                       [UniformShrinkage(1.0, jitter=0.05)], seed=seed)
        ratio[alpha] = _windowed_path_chord(res)
    assert ratio[0.85] < ratio[0.5]


def test_curvature_scaling_concentrates_cracks_where_curved():
    """§4.2.3, Figs. 4 and 15: scaling ζ by κ₁² + κ₂² puts more cracks where the surface
    is curved (a bump on a flat sheet) than on the flat part."""
    pos, faces = primitives.plane(48, rng=3)
    r2 = (pos[:, 0] ** 2 + pos[:, 1] ** 2)
    pos[:, 2] = 0.25 * np.exp(-r2 / (2 * 0.12**2))
    mesh = CrackMesh(pos, faces)
    res = simulate(mesh, SimParams(toughness=0.9),
                   [UniformShrinkage(1.0, jitter=0.05), CurvatureScale("sum_squares")], seed=3)
    s, _, L = directions(res)
    r = np.linalg.norm(s.mean(axis=1)[:, :2], axis=1)
    A = 1.0  # plane area; bump region r < 0.2 (area π·0.04), flat region r > 0.3
    inner, outer = r < 0.2, (r > 0.3) & (np.abs(s.mean(axis=1)[:, :2]).max(axis=1) < 0.45)
    dens_in = L[inner].sum() / (np.pi * 0.2**2)
    dens_out = L[outer].sum() / (0.9**2 - np.pi * 0.3**2) * A
    assert dens_in > 2.0 * dens_out


def test_image_weights_put_cracks_where_the_image_is_dark():
    """§4.2.4, Fig. 9: per-face weights (black = 1, white = 0) from an image drive the
    stress: the dark half cracks, the white half does not."""
    mesh = plane_mesh(seed=5)
    weights = (mesh.centroids()[:, 0] < 0).astype(float)  # left half black
    res = simulate(mesh, SimParams(), [Masked(UniformShrinkage(1.0, jitter=0.05), weights)],
                   seed=5)
    s, _, L = directions(res)
    x = s.mean(axis=1)[:, 0]
    assert L[x < -0.05].sum() > 10 * max(L[x > 0.05].sum(), 1e-9)
    assert L[x < -0.05].sum() > 1.0
    validate(mesh)
