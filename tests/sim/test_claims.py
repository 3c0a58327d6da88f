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


#: Seeds of the seed-aggregated claims (≥ 10 where one run is noisy).
SEEDS = tuple(range(1, 11))


def base_end_angles(res) -> np.ndarray:
    """Angle (degrees) between the surface normal of the base z = 0 and the last few
    edges of every crack chain that ends on it (0° = perpendicular to the base)."""
    P = res.positions
    out = []
    for path in crack_chains(res):
        for ends in (path, path[::-1]):
            if P[ends[-1], 2] < 1e-9:  # this crack ends on the base
                k = min(3, len(ends) - 1)
                d = P[ends[-1]] - P[ends[-1 - k]]
                out.append(np.degrees(np.arccos(min(1.0, abs(d[2]) / np.linalg.norm(d)))))
    return np.array(out)


def test_cracks_meet_a_fixed_boundary_at_right_angles():
    """§4.1, Fig. 5: a glaze fixed at the base of a cup.  Over eight seeds the crack ends
    on the fixed base lie within 30° of perpendicular far more often than the 1/3 an
    isotropic pattern gives there (line directions uniform in the tangent plane), and
    cracks reach the base more often fixed than free (measured: 54 ends, 93 % within
    30°, ≈ 9 binomial standard errors above 1/3; 18 ends on the free base)."""
    ends = {}
    for fixed in (True, False):
        angles = []
        for seed in SEEDS[:8]:
            pos, faces = primitives.cylinder(64, 48, rng=seed)
            mesh = CrackMesh(pos, faces, fixed=(pos[:, 2] < 1e-9) if fixed else None)
            res = simulate(mesh, SimParams(), [UniformShrinkage(1.0, jitter=0.05)], seed=seed)
            angles.append(base_end_angles(res))
        ends[fixed] = np.concatenate(angles)
    a = ends[True]
    n, share, iso = a.size, float(np.mean(a < 30.0)), 1.0 / 3.0
    assert n >= 35, n
    assert share >= 0.75, share
    assert (share - iso) / np.sqrt(iso * (1 - iso) / n) > 5.0, (share, n)
    assert n > 1.8 * ends[False].size, (n, ends[False].size)


def test_lower_alpha_gives_more_jagged_cracks():
    """Eq. 14, Figs. 11–12: α = 0.5 carries less of a node's excess to the new tips than
    α = 0.85, so its cracks turn more per unit length (sim.network.turning_rate), on the
    same input and seed.  Seed-aggregated, with a margin: mean ratio ≥ 1.1 over ten seeds
    and at least 8 of the 10 (measured 1.20, 10 of 10; over seeds 1–20: 1.17, 19 of 20)."""
    from sim import network as nw

    ratios = []
    for seed in SEEDS:
        rate = {}
        for alpha in (0.5, 0.85):
            res = simulate(plane_mesh(seed=seed), SimParams(alpha=alpha, toughness=0.8),
                           [UniformShrinkage(1.0, jitter=0.05)], seed=seed)
            points, edges = nw.crack_graph(res)
            rate[alpha] = nw.turning_rate(points, nw.chains(edges))
        ratios.append(rate[0.5] / rate[0.85])
    ratios = np.array(ratios)
    assert ratios.mean() >= 1.1, ratios
    assert np.sum(ratios > 1.0) >= 8, ratios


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


# ------------------------------------------------------------------ issue 11: realism
from sim import CurvatureBias, Simulation, network  # noqa: E402


def pooled_moments(results, angle_of=None) -> dict[int, float]:
    """m2, m4, m6 (sim.network) over every crack segment of several runs; ``angle_of``
    (points, edges, directions) → angles, default the angle in the xy plane."""
    ang, Ls = [], []
    for r in results:
        pts, e = network.crack_graph(r)
        d, L = network.segments(pts, e)
        ang.append(network.planar_angles(d) if angle_of is None else angle_of(pts, e, d))
        Ls.append(L)
    return network.orientation_moments(np.concatenate(ang), np.concatenate(Ls))


def disk(kind: str, triangles: int):
    """A unit-diameter disk meshed isotropically (sim.isomesh over a 24-triangle fan) or
    cut from a regular grid (primitives.plane without jitter)."""
    from sim.isomesh import isotropic_mesh

    if kind == "grid":
        pos, faces = primitives.plane(int(round(np.sqrt(triangles / 1.57))), jitter=0.0)
        c = pos[faces].mean(axis=1)
        used, faces = np.unique(faces[np.hypot(c[:, 0], c[:, 1]) < 0.5], return_inverse=True)
        return pos[used], faces.reshape(-1, 3)
    k = 24
    t = np.linspace(0, 2 * np.pi, k, endpoint=False)
    P = np.vstack([[0, 0, 0], np.c_[0.5 * np.cos(t), 0.5 * np.sin(t), np.zeros(k)]])
    F = np.array([[0, 1 + i, 1 + (i + 1) % k] for i in range(k)])
    area = 0.5 * k * 0.25 * np.sin(2 * np.pi / k)
    S = isotropic_mesh(P, F, np.sqrt(4 * area / (np.sqrt(3) * triangles)))
    return S.positions, S.faces


def test_no_mesh_imprint_in_the_crack_orientations():
    """Issue 11, part 1: uniform shrinkage has no preferred direction, so neither may its
    cracks.  On a disk (its boundary prefers no direction either) ten seeds of the
    isotropic simulation mesh give m2, m4, m6 ≤ 0.06, where a grid shows its 0°/90°
    edges (the measure sees an imprint).  The paper-scale figure on the mud tile, three
    seeds through the baker: tools/claims.py."""
    runs = {}
    for kind in ("iso", "grid"):
        pos, faces = disk(kind, 4000)
        runs[kind] = [simulate(CrackMesh(pos, faces), SimParams(),
                               [UniformShrinkage(1.0, jitter=0.05)], seed=s) for s in range(1, 11)]
    iso, grid = pooled_moments(runs["iso"]), pooled_moments(runs["grid"])
    assert max(iso.values()) <= 0.06, iso
    assert grid[4] > 0.12 and grid[4] > 2 * iso[4], grid


def _cup(edge=0.025):
    pos, faces = primitives.isotropic_cylinder(edge)
    return pos, faces, np.isclose(pos[:, 2], 0.0)


def _axis_angle(pts, e, d):
    mid = 0.5 * (pts[e[:, 0]] + pts[e[:, 1]])
    return network.planar_angles(d, np.array([0.0, 0.0, 1.0]), mid * [1, 1, 0])


def test_bonded_glaze_meets_its_fixed_base_at_right_angles_without_hoops():
    """Issue 11, part 2 (Fig. 5, §4.1): a glaze bonded to its cup, the paper's initial
    shrinkage plus tension, fixed at the base: ≥ 70 % of the crack length within 5 % of
    the height above the base lies within 20° of the base's normal, and the network has
    no hoops (m2 of the segments' angle to the axis ≤ 0.1)."""
    pos, faces, base = _cup()
    params = SimParams(toughness=0.95, alpha=0.85, residual_constant=0.25, max_events=1100,
                       bonded=True, fixed_hold="along", open_boundary="symmetric")
    res = [simulate(CrackMesh(pos, faces, fixed=base), params,
                    [UniformShrinkage(1.0, rate=0.5, jitter=0.05)], seed=s) for s in (1, 2, 3)]
    near = within = 0.0
    for r in res:
        pts, e = network.crack_graph(r)
        d, L = network.segments(pts, e)
        low = 0.5 * (pts[e[:, 0], 2] + pts[e[:, 1], 2]) < 0.05
        near += L[low].sum()
        within += L[low & (network.line_angle_deg(d, np.array([0, 0, 1.0])) <= 20)].sum()
    assert within / near >= 0.7
    assert pooled_moments(res, _axis_angle)[2] <= 0.1


def test_curvature_bias_follows_the_minimum_curvature_direction_everywhere():
    """Issue 11, part 3 (Fig. 2): on a tube, uniform tension plus the curvature bias puts
    ≥ 60 % of the crack length within 20° of the axis (an equal isotropic stress: about
    30 %), with cracks in every fifth of the height."""
    pos, faces, _ = _cup()
    share = {}
    for bias in (True, False):
        fields = ([UniformShrinkage(0.8, jitter=0.05), CurvatureBias(0.3)] if bias
                  else [UniformShrinkage(1.8, jitter=0.05)])
        num = den = 0.0
        for s in (1, 2, 3):
            r = simulate(CrackMesh(pos, faces), SimParams(toughness=1.2), fields, seed=s)
            pts, e = network.crack_graph(r)
            d, L = network.segments(pts, e)
            num += L[network.line_angle_deg(d, np.array([0, 0, 1.0])) <= 20].sum()
            den += L.sum()
            if bias:
                z = 0.5 * (pts[e[:, 0], 2] + pts[e[:, 1], 2])
                fifths = np.histogram(z, bins=5, range=(0, 1), weights=L)[0]
                assert fifths.min() > 0.1 * L.sum()
        share[bias] = num / den
    assert share[True] >= 0.6 and share[False] < 0.4


def test_shear_lag_keeps_the_foots_relief_near_the_base_of_a_bonded_cup():
    """Issue 11, part 2: the glaze's foot (held along, free across) relieves the axial
    stress.  Without a substrate the relief diffuses up the whole cup, so the longer a
    glaze runs the more its cracks line up with the axis (the preset's m2 0.10 was that
    axial excess); with the substrate's shear lag (``bond_length``, sim.constraints) it
    stays within a few ℓ of the base and the body keeps its biaxial tension."""
    pos, faces, base = _cup()
    ratio = {}
    for bond in (None, 4.0):
        params = SimParams(bonded=True, fixed_hold="along", open_boundary="symmetric",
                           bond_length=bond, toughness=1e9, relax_time_initial=300.0,
                           max_events=0)
        sim = Simulation(CrackMesh(pos, faces, fixed=base), 1)
        sim.run(params, [UniformShrinkage(1.0)])
        r = sim.result()
        c = r.positions[r.faces].mean(axis=1)
        hoop = np.column_stack([-c[:, 1], c[:, 0], np.zeros(len(c))])
        hoop /= np.linalg.norm(hoop, axis=1, keepdims=True)
        ez, eh = r.frames[:, 2], np.einsum("fi,fia->fa", hoop, r.frames)
        szz = np.einsum("fa,fab,fb->f", ez, r.stress, ez)
        shh = np.einsum("fa,fab,fb->f", eh, r.stress, eh)
        body = (c[:, 2] > 0.4) & (c[:, 2] < 0.8)
        ratio[bond] = szz[body].mean() / shh[body].mean()
    assert ratio[None] < 0.8, ratio  # the relief reached the middle of the cup (0.68)
    assert ratio[4.0] > 0.97, ratio  # (0.997)
