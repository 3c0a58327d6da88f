"""Every built-in preset makes the pattern it is named for: the paper's claim measures
(sim.network, as in tests/sim/test_claims.py) applied to each preset's own bake of its
built-in asset — a wood-grain preset that made mud cracks, or a curvature preset whose
cracks ignore the curvature, fails here, not only a preset that made no crack at all.

One bake per preset (64², 3000 simulation triangles, seed 1; mud and mud-jagged also
seed 2), shared by the tests (the image-stress claim has its own bake in test_presets.py).
Each threshold leaves a margin below what seeds 1–3 give (the docstrings give the
measured values)."""

from __future__ import annotations

import numpy as np
import pytest
from test_presets import BUILTIN

from sim import network as nw

SIZE = ["bake.resolution=64", "bake.sim_triangles=3000", "bake.supersample=1"]


class Net:
    """The crack graph of a bake: points, edges, chains, segment directions, lengths and
    midpoints (sim.network)."""

    def __init__(self, result):
        self.result = result
        self.points, self.edges = nw.crack_graph(result.sim)
        self.chains = nw.chains(self.edges)
        self.d, self.L = nw.segments(self.points, self.edges)
        self.mid = self.points[self.edges].mean(axis=1)
        self.degree = nw.degrees_of(self.edges, len(self.points))

    def share_within(self, reference, degrees: float = 20.0, mask=None) -> float:
        return nw.length_share_within(self.d, self.L, reference, degrees, mask)

    def m2_and_null95(self) -> tuple[float, float]:
        """The two-fold orientation moment in the xy plane, and the 95th percentile of it
        when every chain is rotated at random (an isotropic network of the same chains)."""
        th = nw.planar_angles(self.d)
        groups = nw.chain_index(len(self.edges), self.chains)
        null = nw.isotropic_moments(th, self.L, groups, ks=(2,), draws=200, seed=1)[2]
        return nw.orientation_moments(th, self.L, ks=(2,))[2], float(np.quantile(null, 0.95))

    def cells(self) -> int:
        return len(np.unique(self.result.maps["cell_id"].texels))


@pytest.fixture(scope="module")
def net(gl):
    """(name, seed=1) → :class:`Net` of the preset's own bake (baked once, on first use)."""
    from baker.app.api import bake_asset

    cache: dict[tuple[str, int], Net] = {}

    def get(name: str, seed: int = 1) -> Net:
        if (name, seed) not in cache:
            cache[name, seed] = Net(bake_asset(None, name, overrides=SIZE, seed=seed).result)
        return cache[name, seed]

    return get


@pytest.mark.parametrize("name", BUILTIN)
def test_every_preset_bakes_cracks_into_its_mask(net, name):
    res = net(name).result
    assert res.sim.crack_roots.shape[0] > 0 and res.name == name
    mask = res.maps["crack_mask"].texels
    assert mask.shape[:2] == (64, 64) and mask.max() > 0.5 and mask.mean() > 0.001


def test_mud_is_an_isotropic_finished_network_of_cells(net):
    """Fig. 11: uniform shrinkage has no preferred direction (m2 below the 95th percentile
    of its isotropic null: 0.08–0.11 vs 0.17–0.20), every crack is finished (no crack end
    inside the tile), and the cracks close ≥ 30 cells (45–53)."""
    n = net("mud")
    m2, null95 = n.m2_and_null95()
    assert m2 < null95, (m2, null95)
    inside = np.abs(n.points[:, :2]).max(axis=1) < 0.5 - 1e-6
    assert np.sum((n.degree == 1) & inside) == 0
    assert n.cells() >= 30
    assert n.share_within((0.0, 1.0, 0.0)) < 0.5          # not wood: 0.23–0.33


def test_mud_jagged_makes_more_and_shorter_cracks_than_mud(net):
    """Eq. 14 with α = 0.5 instead of 0.85 (same asset and seeds, 1 and 2 pooled): less of
    the excess carried to the tips, so cracks stop sooner — more cells (×1.28; per seed,
    seeds 1–5: ×1.13–1.44) and shorter chains (×0.89; ×0.83–0.94).  (Their turning rate
    is the same as mud's at this size, ×0.92–1.17: see issue 15's note.)"""
    def pooled(name):
        a, b = net(name, 1), net(name, 2)
        return a.cells() + b.cells(), (a.L.sum() + b.L.sum()) / (len(a.chains) + len(b.chains))

    (cells_m, chain_m), (cells_j, chain_j) = pooled("mud"), pooled("mud-jagged")
    assert cells_j >= 1.15 * cells_m, (cells_j, cells_m)
    assert chain_j <= 0.95 * chain_m, (chain_j, chain_m)


def test_mud_curled_lifts_the_rims_of_the_mud_cracks(net):
    """Fig. 13: the same cracks as mud (curl is a post-process), and a curl map that is
    zero for mud, lifted for mud-curled, and lifted only near the cracks (95 % of the
    lifted texels within 2.2–3.0 texels of the crack mask)."""
    from scipy.ndimage import distance_transform_edt

    mud, curled = net("mud").result, net("mud-curled").result
    np.testing.assert_array_equal(curled.sim.crack_roots, mud.sim.crack_roots)
    assert mud.maps["curl"].values().max() == 0.0
    curl = curled.maps["curl"].values()[..., 0]
    assert curl.max() > 0.0
    dist = distance_transform_edt(curled.maps["crack_mask"].texels[..., 0] < 0.5)
    assert np.quantile(dist[curl > 0.25 * curl.max()], 0.95) <= 5.0    # texels


def test_wood_grain_cracks_run_along_the_grain(net):
    """Fig. 7: ≥ 85 % of the crack length within 20° of the grain (y) (0.96–0.98; mud:
    0.23–0.33), and strongly two-fold (m2 0.95–0.96)."""
    n = net("wood-grain")
    assert n.share_within((0.0, 1.0, 0.0)) >= 0.85
    assert n.m2_and_null95()[0] >= 0.8


def test_wood_rings_crack_along_the_radius(net):
    """Fig. 8: ≥ 75 % of the crack length within 20° of the radius from the log's centre
    (0.89–0.92)."""
    n = net("wood-rings")
    assert n.share_within(n.mid * [1.0, 1.0, 0.0]) >= 0.75


def test_glass_impact_cracks_radially_around_the_impact(net):
    """Fig. 3, §4.2.2: the first 30 % of the events crack radially (≥ 60 % of their length
    within 30° of the radius; 0.69), more of all the length is radial than concentric
    (0.44 vs 0.23), and the cracks stay near the impact's radius 0.4 (≥ 85 % of the
    length within r < 0.5; 0.95).  (The concentric cracks do not come later at this size:
    10 % of the late length against 12 % of the early, where tests/sim's impact claim
    asserts > 30 % and +25 points: see issue 15's note.)"""
    n = net("glass-impact")
    ev = n.result.sim.crack_event
    ang = nw.line_angle_deg(n.d, n.mid * [1.0, 1.0, 0.0])
    early = ev <= np.quantile(ev, 0.3)
    assert n.L[early & (ang < 30)].sum() / n.L[early].sum() >= 0.6
    assert n.L[ang < 30].sum() > 1.5 * n.L[ang > 60].sum()
    r = np.linalg.norm(n.mid[:, :2], axis=1)
    assert n.L[r < 0.5].sum() / n.L.sum() >= 0.85


def test_crackle_glaze_cracks_meet_its_fixed_base_at_right_angles(net):
    """§4.1, Fig. 5: the glaze is bonded to the cup and held along its base (z < 0.02);
    the crack ends there are within 30° of perpendicular more often than the 1/3 of an
    isotropic pattern, by more than four binomial standard errors (97–105 ends,
    0.59–0.68: 5.4–7.3 s.e.)."""
    n = net("crackle-glaze")
    P, base = n.points, n.points[:, 2] < 0.02 + 1e-9
    angles = []
    for verts, _ in n.chains:
        for ends in (verts, verts[::-1]):
            if base[ends[-1]] and not base[ends[0]]:
                d = P[ends[-1]] - P[ends[-1 - min(3, len(ends) - 1)]]
                angles.append(np.degrees(np.arccos(min(1.0, abs(d[2]) / np.linalg.norm(d)))))
    a = np.array(angles)
    share, iso = float(np.mean(a < 30.0)), 1.0 / 3.0
    assert a.size >= 50, a.size
    assert (share - iso) / np.sqrt(iso * (1 - iso) / a.size) > 4.0, (share, a.size)


def test_crackle_glass_cracks_the_whole_sphere(net):
    """Uniform shrinkage on a closed sphere: cracks in every octant (the sparsest has
    ≥ 40 % of the mean length; 0.65–0.83) and no unfinished end (none measured)."""
    n = net("crackle-glass")
    octant = (n.mid[:, 0] > 0) + 2 * (n.mid[:, 1] > 0) + 4 * (n.mid[:, 2] > 0)
    per = np.bincount(octant.astype(int), weights=n.L, minlength=8)
    assert per.min() >= 0.4 * per.mean(), per
    assert np.sum(n.degree == 1) <= 2


def test_curvature_bias_cracks_run_along_the_cylinder(net):
    """§4.2.3, Fig. 2: stress along the direction of curvature (around the cylinder) opens
    cracks along its axis: ≥ 60 % of the length within 20° of z (0.72–0.81; ≈ 0.22 for
    isotropic lines)."""
    n = net("curvature-bias")
    assert n.share_within((0.0, 0.0, 1.0)) >= 0.6


def test_curvature_density_concentrates_cracks_on_the_bump(net):
    """§4.2.3, Figs. 4, 15: ζ scaled by κ₁² + κ₂²: crack length per area on the bump
    (r < 0.2) ≥ 2.5× that of the flat part (3.4–4.3×)."""
    n = net("curvature-density")
    r = np.linalg.norm(n.mid[:, :2], axis=1)
    inner = r < 0.2
    outer = (r > 0.3) & (np.abs(n.mid[:, :2]).max(axis=1) < 0.45)
    dens_in = n.L[inner].sum() / (np.pi * 0.2**2)
    dens_out = n.L[outer].sum() / (0.9**2 - np.pi * 0.3**2)
    assert dens_in >= 2.5 * dens_out, (dens_in, dens_out)
