"""Benchmark of the simulation core; prints one ``name: value`` line per figure.

    python tools/bench_sim.py            # full sizes (75k kernels, 19,602-triangle mud)
    python tools/bench_sim.py --quick    # tiny sizes, for a smoke test

Figures (best of ``--repeat`` runs, after JIT warm-up):

* ``isomesh_quad_20k_ms``, ``isomesh_sphere_20k_ms`` — the isotropic simulation mesh
  (:mod:`sim.isomesh`) of ~20,000 triangles over a two-triangle square and over a
  5,120-triangle icosphere;
* ``relax_ms_per_step_75k`` — one relaxation step (Eqs. 4–9) on a 75,272-triangle plane;
* ``separation_ms_75k`` — one separation-tensor pass (Eq. 3) on the same mesh;
* ``mud_19602_sim_s`` — uniform shrinkage on the paper's Fig. 11 mesh size (19,602
  triangles), default parameters, until it stops by itself;
* ``mud_19602_events``, ``mud_19602_rounds``, ``mud_19602_relax_steps`` — what that run did;
* ``events_per_s`` — crack events per second of that run;
* ``crack_insert_us_per_event`` — time in crack insertion (topology edits) per event;
* per material of the paper, at its figure's triangle count (one run each, after
  warm-up): ``<material>_<triangles>_s`` and ``<material>_<triangles>_events`` for mud
  (Fig. 11, finished cracks), mud-jagged (Fig. 12), crackle glaze on a cup fixed at its
  base (Fig. 5, 1,500 events), glass impact on a pane (Fig. 3), wood grain and wood rings
  (Figs. 7–8), curvature-weighted cracks on a bumpy sheet (Fig. 15), curvature bias on a
  tube (Fig. 2) and crackle glass on a sphere (Fig. 1); ``post_19602_ms`` times gap
  widening, side walls, curling, thin-crack data and cells on the finished mud;
* ``periodic_mesh_<k>_ms`` — the flat-torus mesh of a tile (:mod:`sim.periodic`) at 20k
  and 80k triangles; ``mud_tile_<triangles>_s`` / ``_events`` — finished mud on a 1 × 1
  tile, and ``mud_square_<triangles>_s`` / ``_events`` the same on the isotropic square
  with mirror edges (the non-periodic preset's domain), same triangle count.

Scaling (issue 13; ``--scale``, and ``--large`` for the 1M run — minutes each): the
issue's setup, ``SimParams(alpha=0.85, toughness=0.95)`` with ``UniformShrinkage(1.0,
jitter=0.05)`` on ``primitives.plane(cells, rng=1)``, each run in its own subprocess so
that its peak RSS is its own: ``mud_<T>_sim_s``, ``mud_<T>_events``,
``per_event_ms_<T>``, ``mud_<T>_rss_mb`` (and ``mud_<T>_cpu_s_<n>t``, the process's
CPU time: on a shared machine it is disturbed less than the wall time) for T = 19,602,
304,200 (and 999,698 ≈ 1M, printed as ``mud_1000000_…``), with 1 and 2 numba threads (``…_1t`` / ``…_2t``; the
unsuffixed figure is the better of the two), with the default ``SimParams`` or the
overrides of ``--mode`` (``--mode integrator=chebyshev``; ``--tol T`` for
``active_tol=T``); ``mud_<T>_evaluations`` counts the relaxation's force evaluations.
``mud_iso_<T>_…`` (two threads) is the same run on the kind of mesh the baker simulates
on: the isotropic mesh (:func:`sim.isomesh.isotropic_mesh`) of the same triangle count
over a two-triangle square — the jittered grid's rare slivers set its stable step, which
shrinks as the grid grows (λ_max of the stiffness 12.8 at 19,602 triangles, 20.7 at
304,200), the isotropic mesh's does not (7.9 at both).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim import (CrackMesh, CurvatureBias, CurvatureScale, Directional, Impact,  # noqa: E402
                 Rings, SimParams, Simulation, UniformShrinkage, finish_cracks, post,
                 primitives)
from sim import relax, separation  # noqa: E402


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def kernels(cells: int, repeat: int) -> dict[str, float]:
    pos, faces = primitives.plane(cells, rng=1)
    m = CrackMesh(pos, faces)
    n = m.n_vertices
    m.stress[:, 0] = 1.0
    m.stress[:, 1] = 0.6
    g = np.zeros((n, 3))
    disp = np.zeros((n, 3))
    steps = 50
    relax.relax_steps(m.faces, m.W, m.stress, m.fixed, n, 0.05, 1, None, g, disp)
    t_relax = best_of(lambda: relax.relax_steps(m.faces, m.W, m.stress, m.fixed, n, 0.05, steps,
                                                None, g, disp), repeat) / steps
    zeta, lam = np.empty((n, 6)), np.empty(n)

    def sep():
        separation.separation_tensors(m.faces, m.W, m.stress, n, m.kappa, None, m.residual,
                                      zeta, lam, -np.inf)

    sep()
    t_sep = best_of(sep, repeat)
    k = f"{m.n_faces // 1000}k"
    return {f"relax_ms_per_step_{k}": 1e3 * t_relax, f"separation_ms_{k}": 1e3 * t_sep}


def isomesh(triangles: int, repeat: int) -> dict[str, float]:
    from sim.isomesh import blue_noise_tile, isotropic_mesh

    blue_noise_tile()  # made once per process
    quad = (np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0.0]]),
            np.array([[0, 1, 2], [0, 2, 3]]))
    sphere = primitives.icosphere(4)
    out = {}
    k = f"{triangles // 1000}k"
    for name, (P, F) in (("quad", quad), ("sphere", sphere)):
        area = 0.5 * np.linalg.norm(np.cross(P[F[:, 1]] - P[F[:, 0]], P[F[:, 2]] - P[F[:, 0]]),
                                    axis=1).sum()
        h = np.sqrt(4 * area / (np.sqrt(3) * triangles))
        out[f"isomesh_{name}_{k}_ms"] = 1e3 * best_of(lambda: isotropic_mesh(P, F, h), repeat)
    return out


def periodic_tile(triangles: tuple[int, ...], mud_triangles: int, repeat: int
                  ) -> dict[str, float]:
    from sim import periodic
    from sim.isomesh import isotropic_mesh

    out: dict[str, float] = {}
    for t in triangles:
        h = np.sqrt(4.0 / (np.sqrt(3.0) * t))
        out[f"periodic_mesh_{t // 1000}k_ms"] = 1e3 * best_of(
            lambda: periodic.periodic_mesh((1.0, 1.0), h, seed=1), repeat)
    h = np.sqrt(4.0 / (np.sqrt(3.0) * mud_triangles))
    quad = (np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]]),
            np.array([[0, 1, 2], [0, 2, 3]]))
    for name in ("tile", "square"):
        if name == "tile":
            m = periodic.crack_mesh(periodic.periodic_mesh((1.0, 1.0), h, seed=1), (1.0, 1.0))
            params = SimParams()
        else:
            S = isotropic_mesh(*quad, h, seed=1)
            m = CrackMesh(S.positions, S.faces)
            params = SimParams(open_boundary="symmetric")
        sim = Simulation(m, 1)
        t0 = time.perf_counter()
        sim.run(params, [UniformShrinkage(1.0, jitter=0.05)])
        finish_cracks(sim, params)
        out[f"mud_{name}_{m.n_input_faces}_s"] = time.perf_counter() - t0
        out[f"mud_{name}_{m.n_input_faces}_events"] = sim.n_events
    return out


def mud(cells: int, repeat: int) -> dict[str, float]:
    params = SimParams()
    field = [UniformShrinkage(1.0, jitter=0.05)]
    warm = Simulation(CrackMesh(*primitives.plane(6, rng=1)), 1)
    warm.run(params, field)  # JIT warm-up of every kernel on the path
    loop = sys.modules["sim.simulate"]  # its crack_node is wrapped to time insertions
    best = None
    for _ in range(repeat):
        pos, faces = primitives.plane(cells, rng=1)
        s = Simulation(CrackMesh(pos, faces), 1)
        rounds = [0]
        insert = [0.0]
        orig_queue, orig_crack = s._queue, loop.crack_node

        def queue(lam, p):
            rounds[0] += 1
            return orig_queue(lam, p)

        def timed_crack(*a, **kw):
            t = time.perf_counter()
            out = orig_crack(*a, **kw)
            insert[0] += time.perf_counter() - t
            return out

        s._queue = queue
        loop.crack_node = timed_crack
        t = time.perf_counter()
        s.run(params, field)
        dt = time.perf_counter() - t
        loop.crack_node = orig_crack  # the wrapper itself costs ~1 µs per event
        if best is None or dt < best[0]:
            best = (dt, s.n_events, rounds[0], s.n_steps, insert[0])
    dt, ev, rounds, steps, ins = best
    k = 2 * cells * cells
    return {f"mud_{k}_sim_s": dt, f"mud_{k}_events": ev, f"mud_{k}_rounds": rounds,
            f"mud_{k}_relax_steps": steps, "events_per_s": ev / dt,
            "crack_insert_us_per_event": 1e6 * ins / max(ev, 1)}


def _bump(cells: int):
    pos, faces = primitives.plane(cells, rng=1)
    pos[:, 2] = 0.25 * np.exp(-(pos[:, 0] ** 2 + pos[:, 1] ** 2) / (2 * 0.12**2))
    return pos, faces


def materials(scale: int) -> dict[str, float]:
    """One run per material at the paper's triangle counts (``scale`` divides cells)."""
    mud = [UniformShrinkage(1.0, jitter=0.05)]
    d = lambda n: max(n // scale, 4)  # noqa: E731
    cases = {
        # name: (mesh, fields, params, fixed, finish)
        "mud_finished": (primitives.plane(d(99), rng=1), mud, SimParams(), None, True),
        "mud_jagged": (primitives.plane(d(99), rng=1), mud, SimParams(alpha=0.5), None, True),
        "glaze": (primitives.cylinder(d(199), d(100), rng=1),
                  [UniformShrinkage(0.0, rate=1.0, jitter=0.05)],
                  SimParams(residual_constant=0.25, max_events=1500 // scale), "base", False),
        "impact": (primitives.plane(d(49), rng=1), [Impact((0, 0, 0), 0.4)],
                   SimParams(toughness=1.5), None, False),
        "wood_grain": (primitives.plane(d(199), rng=1),
                       [Directional.across_grain((0, 1, 0), (0, 0, 1))],
                       SimParams(toughness=1.0), None, False),
        "wood_rings": (primitives.plane(d(199), rng=1), [Rings((0, 0, 0), (0, 0, 1))],
                       SimParams(toughness=1.0), None, False),
        "curvature_density": (_bump(d(122)), mud + [CurvatureScale("sum_squares")],
                              SimParams(toughness=0.9), None, False),
        "curvature_bias": (primitives.cylinder(d(230), d(230), rng=1),
                           mud + [CurvatureBias(0.3)], SimParams(), None, False),
        "crackle_glass": (primitives.icosphere(max(6 - scale // 2, 2)), mud, SimParams(),
                          None, False),
    }
    out: dict[str, float] = {}
    for name, ((pos, faces), fields, params, fixed, finish) in cases.items():
        mask = (pos[:, 2] < 1e-9) if fixed == "base" else None
        sim = Simulation(CrackMesh(pos, faces, fixed=mask), 1)
        t = time.perf_counter()
        sim.run(params, fields)
        if finish:
            finish_cracks(sim, params)
        dt = time.perf_counter() - t
        k = faces.shape[0]
        out[f"{name}_{k}_s"] = dt
        out[f"{name}_{k}_events"] = sim.n_events
        if name == "mud_finished":
            res = sim.result()
            t = time.perf_counter()
            wid = post.widen_to(res, 0.5 * sim.mesh.mean_edge_length)
            post.side_walls(res, wid, 0.02)
            post.curl(res, wid)
            post.thin_crack_data(res)
            post.cells(res)
            out[f"post_{k}_ms"] = 1e3 * (time.perf_counter() - t)
    return out


def parse_mode(spec: str) -> dict:
    """``"integrator=chebyshev,active_tol=0.01"`` → SimParams overrides."""
    out: dict = {}
    for item in filter(None, spec.split(",")):
        key, _, value = item.partition("=")
        if key not in SimParams.__dataclass_fields__ or not value:
            raise SystemExit(f"--mode {spec!r}: expected key=value with a SimParams field")
        try:
            out[key] = None if value == "none" else float(value)
        except ValueError:
            out[key] = value
    return out


def _iso_square(triangles: int):
    """The isotropic mesh of about ``triangles`` triangles over a two-triangle unit square."""
    from sim.isomesh import isotropic_mesh
    quad = np.array([[-0.5, -0.5, 0], [0.5, -0.5, 0], [0.5, 0.5, 0], [-0.5, 0.5, 0.0]])
    S = isotropic_mesh(quad, np.array([[0, 1, 2], [0, 2, 3]]),
                       np.sqrt(4.0 / (np.sqrt(3.0) * triangles)))
    return S.positions, S.faces


def scale_run(cells: int, threads: int, mode: str, iso: bool = False) -> dict:
    """One issue-13 run in this process (called in a subprocess by :func:`scaling`); with
    ``iso`` on the isotropic square of the same triangle count."""
    import resource

    import numba

    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))  # env may cap it
    params = SimParams(alpha=0.85, toughness=0.95, **parse_mode(mode))
    field = [UniformShrinkage(1.0, jitter=0.05)]
    Simulation(CrackMesh(*primitives.plane(6, rng=1)), 1).run(params, field)  # JIT
    mesh = CrackMesh(*(_iso_square(2 * cells * cells) if iso else primitives.plane(cells, rng=1)))
    sim = Simulation(mesh, 1)
    t, c = time.perf_counter(), time.process_time()
    sim.run(params, field)
    dt = time.perf_counter() - t
    return {"sim_s": dt, "cpu_s": time.process_time() - c, "events": sim.n_events,
            "steps": sim.n_steps, "evaluations": sim.n_evaluations,
            "per_event_ms": 1e3 * dt / max(sim.n_events, 1),
            "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "faces": mesh.n_input_faces, "mode": mode}


def _scale_subprocess(cells: int, threads: int, mode: str, iso: bool = False) -> dict:
    cmd = [sys.executable, __file__, "--scale-run", str(cells), str(threads), mode]
    done = subprocess.run(cmd + (["iso"] if iso else []), capture_output=True, text=True,
                          check=False)
    if done.returncode != 0:
        raise RuntimeError(f"scaling run {cells} cells, {threads} threads failed:\n"
                           f"{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def scaling(large: bool, mode: str, quick: bool = False) -> dict[str, float]:
    out: dict[str, float] = {}
    sizes = [8] if quick else [99, 390] + ([707] if large else [])
    for cells in sizes:
        T = 2 * cells * cells
        name = 1000000 if cells == 707 else T
        best = None
        for threads in (1, 2):
            r = _scale_subprocess(cells, threads, mode)
            for k in ("sim_s", "cpu_s", "events", "evaluations", "per_event_ms", "rss_mb"):
                key = f"per_event_ms_{name}" if k == "per_event_ms" else f"mud_{name}_{k}"
                out[f"{key}_{threads}t"] = r[k]
            if best is None or r["sim_s"] < best["sim_s"]:
                best = r
        out[f"mud_{name}_sim_s"] = best["sim_s"]
        out[f"mud_{name}_events"] = best["events"]
        out[f"per_event_ms_{name}"] = best["per_event_ms"]
        out[f"mud_{name}_rss_mb"] = best["rss_mb"]
        if cells != 707:
            r = _scale_subprocess(cells, 2, mode, iso=True)
            for k in ("faces", "sim_s", "events", "evaluations", "per_event_ms"):
                out[f"mud_iso_{name}_{k}"] = r[k]
    return out


def main(argv=None) -> int:
    if argv is None and len(sys.argv) > 1 and sys.argv[1] == "--scale-run":
        print(json.dumps(scale_run(int(sys.argv[2]), int(sys.argv[3]), sys.argv[4],
                                   sys.argv[5:] == ["iso"])))
        return 0
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-materials", action="store_true", help="skip the per-material runs")
    ap.add_argument("--scale", action="store_true",
                    help="also the issue-13 scaling runs at 19,602 and 304,200 triangles")
    ap.add_argument("--large", action="store_true", help="with --scale: also ~1M triangles")
    ap.add_argument("--only-scale", action="store_true", help="only the scaling runs")
    ap.add_argument("--mode", default="",
                    help="SimParams overrides of the scaling runs, e.g. integrator=chebyshev")
    ap.add_argument("--tol", default=None,
                    help="shorthand for --mode active_tol=TOL (none: the global kernels)")
    a = ap.parse_args(argv)
    if a.tol is not None:
        a.mode = ",".join(filter(None, [a.mode, f"active_tol={a.tol}"]))
    if a.only_scale:
        for name, value in scaling(a.large, a.mode, a.quick).items():
            print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
        return 0
    kcells, mcells = (20, 12) if a.quick else (194, 99)  # 194 → 75,272; 99 → 19,602
    figures = {**isomesh(2000 if a.quick else 20000, a.repeat), **kernels(kcells, a.repeat),
               **mud(mcells, a.repeat)}
    figures.update(periodic_tile((2000,) if a.quick else (20000, 80000),
                                 1000 if a.quick else 19602, a.repeat))
    if not a.no_materials:
        materials(8)  # warm-up of every field's and post-process's kernels
        figures.update(materials(8 if a.quick else 1))
    if a.scale:
        figures.update(scaling(a.large, a.mode, a.quick))
    for name, value in figures.items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
