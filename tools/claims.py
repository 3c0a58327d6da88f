"""The paper's claims and the realism figures of the presets, measured; prints one
``name: value`` line per figure.

    python tools/claims.py                 # every figure, each preset's default tier
    python tools/claims.py --only mud,glaze
    python tools/claims.py --quality paper # every preset at its paper tier
    python tools/claims.py --quick         # tiny meshes, one seed (a smoke test)

Every figure is measured on the crack graph of a bake's simulation (the crack root
vertices and edges, as in ``<asset>_cracks.json``; :mod:`sim.network`), simulated through
the baker's own stages — the preset's built-in asset, its output mesh L, the isotropic
simulation mesh S, the passes and the finishing — for seeds 1–3 (pooled) unless noted:

* ``mud_m2``, ``mud_m4``, ``mud_m6`` — orientation moments of the mud tile's cracks
  (uniform shrinkage, no finishing); ``mud_null_m4_median``/``_p90`` — the same cracks
  each rotated at random (200 draws); ``mud_m4_seeds_4_6``, ``_7_9`` — other seeds;
  ``mud_m4_interior`` (with its null's p90, ``mud_null_m4_interior_p90``) — the segments
  at least ``MUD_INTERIOR`` from the tile's edges, ``mud_m4_edge_band`` — those within
  ``MUD_EDGE_BAND`` of them (the mirror edges: cracks meet them at right angles, a
  boundary's physics, not the mesh's), ``mud_disk_m2``/``_m4``/``_m6`` — the same run on
  a disk of the same edge length (a boundary that prefers no direction);
* ``tortuosity_ratio`` — turning rate (rad per unit length) of α 0.5 (mud-jagged) over
  α 0.85 (mud), no finishing (Eq. 14, Figs. 11–12);
* ``mud_closed_ends`` — share of the finished mud's crack ends on a crack or the
  boundary (§5); ``mud_t_junctions`` — share of its junctions that are T-like, branches
  taken two edge lengths out;
* ``wood_grain_within20`` — crack length within 20° of the grain (Fig. 7);
  ``wood_rings_radial20`` — within 20° of the radius (Fig. 8);
* ``impact_radial_first30``/``_last30`` — crack length within 20° of the radius among
  the crack edges of the first / last 30 % of events (by the edges' event quantiles, as
  the claim test) (Fig. 3);
* ``glaze_base_perpendicular20`` — crack length within 5 % of the height above the
  cup's fixed base that lies within 20° of the base's normal (Fig. 5);
  ``glaze_axis_m2`` — m2 of every segment's angle to the cup's axis (0: no hoops);
  ``glaze_teapot_edges``, ``glaze_teapot_cells`` — the teapot's crackle network (Fig. 6);
* ``curvature_bias_axis20`` — crack length within 20° of the tube's axis (Fig. 2),
  ``curvature_isotropic_axis20`` — the same run with the bias replaced by an equal
  isotropic stress, ``curvature_bias_min_fifth`` — the least cracked fifth of the height's
  share of the crack length;
* ``image_stress_letters`` — crack length per unit area inside the letters over outside
  them, first pass (Fig. 9);
* ``tube_m2``/``_m4``/``_m6`` — orientation moments of the segments' angles to the axis
  for plain uniform shrinkage (1.8, above τ) of a bonded layer on the curvature-bias tube
  (rims symmetric, no bias; ``tube_m2_interior``: ≥ ``MUD_INTERIOR`` from the mirror
  rims, where cracks run along them), and ``sphere_m2``/``_m4``/``_m6`` the same to the
  meridians on crackle glass's sphere (below 60° latitude, no finishing; angles in the
  sphere's own tangent plane, :func:`sim.network.angles_to_meridian`): no imprint of the
  mesh on a curved asset either.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.app.builtin_assets import build_asset  # noqa: E402
from baker.app.presets import apply_overrides  # noqa: E402
from baker.pipeline.load import load_mesh  # noqa: E402
from baker.pipeline.output_mesh import output_mesh  # noqa: E402
from baker.pipeline.simulate import simulate_on  # noqa: E402
from sim import FIXED, FREE, network as nw  # noqa: E402
from sim.post import cells  # noqa: E402

SEEDS = (1, 2, 3)
MUD_INTERIOR = 0.1  #: ≈ 9 simulation edges at the default tier, ⅔ of the crack spacing
MUD_EDGE_BAND = 0.05
TEAPOT = Path(__file__).resolve().parents[2] / "shared" / "meshes" / "teapot.stl"


class Runner:
    """Simulates presets through the baker's stages at a quality tier (None: the preset's
    own values); ``quick`` shrinks every simulation to a smoke test."""

    def __init__(self, quick: bool, quality: str | None = None):
        self.quick = quick
        self.quality = quality
        self.seeds = (1,) if quick else SEEDS

    def runs(self, preset: str, overrides=(), seeds=None, source=None):
        """[(SimResult, h, L)] for each seed (h: S's mean edge, L: the output mesh)."""
        over = ([f"quality={self.quality}"] if self.quality else []) + list(overrides) + (
            ["bake.sim_triangles=2500", "sim.max_events=400", "asset.edge=0.03"]
            if self.quick else [])
        p = apply_overrides(preset, over)
        mesh = build_asset(p.asset, p.asset_name) if source is None else load_mesh(source)
        timings: dict[str, float] = {}
        L, simplified = output_mesh(mesh, p.bake, timings, [])
        out = []
        for s in (self.seeds if seeds is None else seeds):
            res, h = simulate_on(L, mesh, simplified, p.bake, p.passes(), s, timings,
                                 p.fixed_selector())
            out.append((res, h, L))
        return out


def graph(runs):
    """The pooled crack graph of several runs: points, edges, directions, lengths."""
    pts, edges = nw.concat_graphs([nw.crack_graph(r) for r, *_ in runs])
    d, L = nw.segments(pts, edges)
    return pts, edges, d, L


def chain_groups(runs):
    groups, off = [], 0
    for r, *_ in runs:
        _, e = nw.crack_graph(r)
        ch = nw.chains(e)
        groups.append(nw.chain_index(e.shape[0], ch) + off)
        off += len(ch)
    return np.concatenate(groups)


def on_boundary(r) -> np.ndarray:
    """(P,) whether each crack-graph point (root) lies on an open or fixed boundary."""
    flags = np.zeros(r.positions.shape[0], np.uint8)
    np.bitwise_or.at(flags, r.vertex_root, r.vertex_flags)
    return (flags[np.unique(r.crack_roots)] & (FREE | FIXED)) != 0


def mud(run: Runner) -> dict:
    out = {}
    runs = run.runs("mud", ["bake.finish=false"])
    pts, e, d, L = graph(runs)
    th = nw.planar_angles(d)
    for k, v in nw.orientation_moments(th, L).items():
        out[f"mud_m{k}"] = v
    null = nw.isotropic_moments(th, L, chain_groups(runs), draws=200)[4]
    out["mud_null_m4_median"] = float(np.median(null))
    out["mud_null_m4_p90"] = float(np.quantile(null, 0.9))
    mid = 0.5 * (pts[e[:, 0]] + pts[e[:, 1]])
    to_edge = 0.5 * apply_overrides("mud", []).asset.size - np.abs(mid[:, :2]).max(axis=1)
    inner, band = to_edge >= MUD_INTERIOR, to_edge < MUD_EDGE_BAND
    out["mud_m4_interior"] = nw.orientation_moments(th[inner], L[inner])[4]
    out["mud_null_m4_interior_p90"] = float(np.quantile(nw.isotropic_moments(
        th[inner], L[inner], chain_groups(runs)[inner], draws=200)[4], 0.9))
    out["mud_m4_edge_band"] = nw.orientation_moments(th[band], L[band])[4]
    p = apply_overrides("mud", [])
    disk_triangles = round(p.bake.sim_triangles * np.pi / 4)  # the same edge length
    _, _, dd, Ld = graph(run.runs("mud", ["bake.finish=false", "asset.kind=log",
                                          f"asset.radius={0.5 * p.asset.size}",
                                          f"bake.sim_triangles={disk_triangles}"]))
    for k, v in nw.orientation_moments(nw.planar_angles(dd), Ld).items():
        out[f"mud_disk_m{k}"] = v
    if not run.quick:
        for seeds in ((4, 5, 6), (7, 8, 9)):
            _, _, d2, L2 = graph(run.runs("mud", ["bake.finish=false"], seeds))
            out[f"mud_m4_seeds_{seeds[0]}_{seeds[-1]}"] = \
                nw.orientation_moments(nw.planar_angles(d2), L2)[4]
    turn = {}
    for preset in ("mud", "mud-jagged"):
        rs = runs if preset == "mud" else run.runs(preset, ["bake.finish=false"])
        p, e2, _, _ = graph(rs)
        turn[preset] = nw.turning_rate(p, nw.chains(e2))
    out["tortuosity_ratio"] = turn["mud-jagged"] / turn["mud"]
    fin = run.runs("mud")
    ends = tot = 0.0
    angles = []
    for r, h, _ in fin:
        p, e2 = nw.crack_graph(r)
        share = nw.closed_end_share(e2, p.shape[0], on_boundary(r))
        n_ends = int((nw.degrees_of(e2, p.shape[0]) == 1).sum())
        ends += share * n_ends if n_ends else 0.0
        tot += n_ends
        angles.append(nw.junction_angles(p, e2, 2.0 * h))
    out["mud_closed_ends"] = ends / tot if tot else 1.0
    out["mud_t_junctions"] = nw.t_junction_share(np.concatenate(angles))
    return out


def wood_and_glass(run: Runner) -> dict:
    out = {}
    _, _, d, L = graph(run.runs("wood-grain"))
    out["wood_grain_within20"] = nw.length_share_within(d, L, np.array([0.0, 1.0, 0.0]), 20)
    pts, e, d, L = graph(run.runs("wood-rings"))
    radial = 0.5 * (pts[e[:, 0]] + pts[e[:, 1]]) * [1, 1, 0]
    out["wood_rings_radial20"] = nw.length_share_within(d, L, radial, 20)
    runs = run.runs("glass-impact")
    pts, e, d, L = graph(runs)
    radial = 0.5 * (pts[e[:, 0]] + pts[e[:, 1]]) * [1, 1, 0]
    ev = [r.crack_event for r, *_ in runs]  # as the claim test: quantiles of the edges' events
    first = np.concatenate([e <= np.quantile(e, 0.3) for e in ev])
    last = np.concatenate([e > np.quantile(e, 0.7) for e in ev])
    out["impact_radial_first30"] = nw.length_share_within(d, L, radial, 20, first)
    out["impact_radial_last30"] = nw.length_share_within(d, L, radial, 20, last)
    return out


def glaze(run: Runner) -> dict:
    out = {}
    pts, e, d, L = graph(run.runs("crackle-glaze"))
    low = 0.5 * (pts[e[:, 0], 2] + pts[e[:, 1], 2]) < 0.05  # the cup is 1 high
    out["glaze_base_perpendicular20"] = nw.length_share_within(
        d, L, np.array([0.0, 0.0, 1.0]), 20, low)
    out["glaze_axis_m2"] = nw.orientation_moments(nw.angles_to_axis(pts, e, (0, 0, 1)), L)[2]
    if TEAPOT.exists() and not run.quick:
        (r, *_), = run.runs("crackle-glaze", seeds=(1,), source=TEAPOT)
        out["glaze_teapot_edges"] = int(r.crack_roots.shape[0])
        out["glaze_teapot_cells"] = int(np.unique(cells(r)).size)
    return out


def curvature(run: Runner) -> dict:
    out = {}
    pts, e, d, L = graph(run.runs("curvature-bias"))
    axis = np.array([0.0, 0.0, 1.0])
    out["curvature_bias_axis20"] = nw.length_share_within(d, L, axis, 20)
    z = 0.5 * (pts[e[:, 0], 2] + pts[e[:, 1], 2])
    fifths = np.histogram(z, bins=5, range=(0.0, 1.0), weights=L)[0]
    out["curvature_bias_min_fifth"] = float(fifths.min() / L.sum())
    # the bias on a tube of radius r adds scale/r along the hoop: the same, isotropically
    p = apply_overrides("curvature-bias", [])
    bias = dict(p.fields[1].params)["scale"] / p.asset.radius
    uniform = dict(p.fields[0].params)["initial"]
    _, _, d, L = graph(run.runs("curvature-bias", [f"fields.0.initial={uniform + bias}",
                                                   "fields.1.scale=0.0"]))
    out["curvature_isotropic_axis20"] = nw.length_share_within(d, L, axis, 20)
    return out


def image_stress(run: Runner) -> dict:
    from baker.formats.images import read_grayscale
    from baker.pipeline.fields import sample_bilinear

    (r, _, L), = run.runs("image-stress", seeds=(1,))
    p = apply_overrides("image-stress", [])
    img = read_grayscale(Path(p.source).parent / dict(p.fields[0].params)["image"])
    letters = 1.0 - img  # stress weight: 1 in the (black) letters
    roots = np.unique(r.crack_roots)
    corner = np.full(r.positions.shape[0], -1, np.int64)
    corner[r.vertex_root[r.faces.ravel()]] = np.arange(r.faces.size)  # one corner per root
    f, k = np.divmod(corner[roots], 3)
    uv = np.einsum("pj,pjd->pd", r.corner_bary[f, k], L.uv[L.atlas_faces[r.face_param[f]]])
    w = sample_bilinear(letters, uv)
    pts, e = nw.crack_graph(r)
    _, seg = nw.segments(pts, e)
    inside = 0.5 * (w[e[:, 0]] + w[e[:, 1]]) > 0.5
    first = r.crack_pass == 0
    area_in = float((letters > 0.5).mean())
    dens_in = seg[first & inside].sum() / max(area_in, 1e-9)
    dens_out = seg[first & ~inside].sum() / max(1.0 - area_in, 1e-9)
    return {"image_stress_letters": float(dens_in / max(dens_out, 1e-9))}


def curved(run: Runner) -> dict:
    out = {}
    pts, e, _, L = graph(run.runs("curvature-bias", [
        "fields.0.initial=1.8", "fields.1.scale=0.0", "sim.bonded=true",
        "sim.open_boundary=symmetric"]))
    ang = nw.angles_to_axis(pts, e, (0, 0, 1))
    for k, v in nw.orientation_moments(ang, L).items():
        out[f"tube_m{k}"] = v
    z = 0.5 * (pts[e[:, 0], 2] + pts[e[:, 1], 2])  # the tube is 1 high; its rims are mirrors
    inner = (z >= MUD_INTERIOR) & (z <= 1.0 - MUD_INTERIOR)
    out["tube_m2_interior"] = nw.orientation_moments(ang[inner], L[inner])[2]
    pts, e, _, L = graph(run.runs("crackle-glass", ["bake.finish=false"]))
    mid = 0.5 * (pts[e[:, 0]] + pts[e[:, 1]])
    low = np.abs(mid[:, 2]) < np.sin(np.radians(60)) * np.linalg.norm(mid, axis=1)
    ang = nw.angles_to_meridian(pts, e, (0, 0, 1))  # in the sphere's own tangent plane
    for k, v in nw.orientation_moments(ang[low], L[low]).items():
        out[f"sphere_m{k}"] = v
    return out


GROUPS = {"mud": mud, "wood": wood_and_glass, "glaze": glaze, "curvature": curvature,
          "image": image_stress, "curved": curved}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny meshes, one seed")
    ap.add_argument("--quality", help="the presets' quality tier (draft, paper)")
    ap.add_argument("--only", default=",".join(GROUPS), help="comma-separated groups: "
                    + ", ".join(GROUPS))
    a = ap.parse_args(argv)
    run = Runner(a.quick, a.quality)
    for g in a.only.split(","):
        if g not in GROUPS:
            ap.error(f"--only: unknown group {g!r}; expected some of {', '.join(GROUPS)}")
        for name, value in GROUPS[g](run).items():
            print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}",
                  flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
