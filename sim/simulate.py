"""The crack-pattern simulation loop (Iben & O'Brien 2009, §3.1).

    1. initialise the stress field from the heuristics, optionally relax it;
    2. compute every node's separation tensor (Eq. 3) and queue the failing nodes;
    3. while a node fails: crack it (§4.3), relax (Eqs. 4–9, plus per-step stress rates),
       update the queue.

Relaxation is specified in *simulated time* (Σ Δt), not in steps, so that presets do not
depend on the step size.  Δt is chosen per pass from the stiffness of the mesh
(:func:`sim.relax.stable_dt`) and only shrinks if cracking stiffens it.

Rounds.  The paper cracks one node, relaxes, then re-evaluates every node.  The
re-evaluation (Eq. 3 everywhere) dominates the cost, so by default a *round* cracks
several failing nodes at once and re-evaluates once.  A round takes, in decreasing
``v⁺`` order, nodes that

* have ``v⁺ ≥ τ + round_band · (v⁺_max − τ)`` — only the nodes the sequential queue
  would also reach next (a low, marginal node waits: a growing crack may relieve it);
* lie at least ``min_crack_separation`` mean edge lengths from every node cracked
  earlier in the round, with a one-ring untouched by them — cracks that far apart do
  not interact within one relaxation interval;

and then relaxes ``relax_time_per_event`` × (number of events) so that the relaxation
per event matches the paper's.  ``max_cracks_per_round = 1`` restores the paper's
one-crack-per-evaluation loop.  The rounds are a measured departure: a round's nodes crack
on a stress field the others' cracks have not relieved yet, so they make more cracks —
against the paper's loop on the mud plane (means over seeds, ``tools/bench_rounds.py``)
+19–28 % crack length, +14–25 % events, +18–43 % cells (1,900–20,900 triangles), at
a third to a half of its time.  ``round_band = 0.85`` brings that to +0–3 %, +0–4 %,
−5–+7 % at about half the paper loop's time; it is not the default because the bonded
glaze without a shear lag depends on the rounds: with the paper's loop its cracks line up
with the cup's axis (m2 of the angle to it 0.34, signed +0.34; 0.28 at band 0.85, 0.06 at
0.5) as the foot's relief spreads up the cup; with ``bond_length`` 4 band 0.85 gives 0.07.
``tests/sim/test_simulate.py`` pins the bias.

Relaxation time and resolution (see :mod:`sim.relax`).  Δt is dimensionless and does
not depend on element size or mesh scale; relief spreads about one element ring per unit
time.  A preset tuned at edge length ``h_ref`` keeps its pattern in world units on a mesh
of edge length ``h`` when the relaxation per event is multiplied by ``h_ref / h`` (cracks
advance one edge per event, so a crack front crosses a world distance in ``∝ 1/h``
events, and relief must spread the same world distance meanwhile) and the initial
relaxation by ``(h_ref / h)²`` (pure diffusion time).  Give ``reference_edge_length`` to
apply this; without it the times are used as given, and a pattern keeps its size in
units of triangles instead.

Stop conditions: no node above τ (and no stress rate that could raise one), a stress rate
that has raised the stress by :data:`STALL_TAUS` × τ since the last event without one
(``"stalled"``: the nodes that still fail are blocked — their fans cannot be split), the
event limit, the relaxation-step limit, or the wall-clock budget.
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from . import chunks as _chunks, relax, separation
from .active import LocalRelaxation
from .chebyshev import DAMPING, ChebyshevRelaxation
from .constraints import Projectors
from .crack import CrackPolicy, crack_node
from .fields.base import StressField
from .mesh import CrackMesh, SimResult
from .periodic import min_image


OPEN_BOUNDARIES = ("free", "symmetric")
# Default of SimParams.active_tol: the global kernels.  Measured on the issue-13 mud setup
# (tools/compare_modes.py, tools/bench_sim.py --scale), local relaxation at 0.01 costs
# as much CPU per event as the global loop or more (relief zones stay active, see
# docs/simulation.md) and shifts the T-junction share by ~5 points; a tolerance large
# enough to pay (0.1) changes the pattern.  It stays opt-in until one is both.
ACTIVE_TOL: float | None = None
FIXED_HOLDS = ("all", "along")
STALL_TAUS = 4.0  #: a rate-driven pass stops after raising the stress this many τ without an event
INTEGRATORS = ("auto", "euler", "chebyshev")
#: ``integrator = "auto"`` integrates a pass by Chebyshev steps from this many faces on
#: (the size from which the face chunks of :mod:`sim.chunks` split the mesh), by Euler
#: below it — every preset's default tier, bit for bit as before.  Why: at 300k triangles
#: RKC takes ~0.6× the time of the Euler loop and lands closer to the flow both integrate
#: than the Euler loop itself (docs/simulation.md, "Chebyshev integration").
AUTO_CHEBYSHEV_FACES = 2 * _chunks.CHUNK_FACES


@dataclass(frozen=True)
class SimParams:
    """Settings of one simulation pass.

    Attributes
    ----------
    toughness : τ, material toughness (stress units: a node fails when the largest
        eigenvalue of its normalised separation tensor exceeds it, §3.4).  Under uniform
        isotropic tension c every interior node has v⁺ = c (see :mod:`sim.separation`).
    alpha : α of Eq. 14 in [0, 1]: 0.5 jagged, 0.8–0.9 long straight cracks.
    residual_constant : added to the residual v* (§4.3; 0.25 for glaze), stress units.
    snap_edge_deg, snap_crack_deg : θ₁, θ₂ of Fig. 10 (degrees).
    min_area_fraction : smallest piece a split may leave, × mean input triangle area.
    relax_time_initial : relaxation before the first crack (§3.1 step 1), simulated time.
    relax_time_per_event : relaxation after each crack event, simulated time.
    max_events, max_relax_steps, time_budget_s : stop conditions (per pass).
    max_cracks_per_round : cracks per evaluation (1 = the paper's loop).
    min_crack_separation : minimum distance between cracks of one round, in mean edge
        lengths.
    round_band : only nodes with v⁺ ≥ τ + round_band·(v⁺_max − τ) join a round.
    dt_safety : Δt as a fraction of the largest energy-stable step (≤ 1).
    reference_edge_length : edge length the relaxation times were tuned at (mesh
        units), or None to use them as given.
    bonded : relax as a layer bonded to its substrate: the virtual displacement (Eq. 4)
        is projected onto the surface's tangent plane (glaze; a departure from the
        paper, see :mod:`sim.constraints`).
    open_boundary : ``"free"`` (the paper, §4.1) or ``"symmetric"``: open-boundary nodes
        slide along the boundary but not across it, as on a mirror plane — a tile cut
        out of a larger field (a departure, see :mod:`sim.constraints`).  Fixed
        boundaries stay fixed either way.
    fixed_hold : ``"all"`` (the paper, §4.1: a fixed node does not move) or ``"along"``:
        a fixed node is held along the boundary only and moves freely across it — the
        base of a bonded glaze (a departure, see :mod:`sim.constraints`).
    bond_length : the shear-lag length of a bonded layer, in mean edge lengths h of the
        mesh (like the relaxation times it keeps its size in triangles; with
        ``reference_edge_length`` its world size), or None (the paper: no substrate).
        The substrate pulls each node back towards where it was bonded
        (:func:`sim.relax.relax_steps` ``anchor`` k = 1 / bond_length²), so the relief of a
        free edge or a crack reaches about this far into the layer instead of spreading
        through all of it (a departure, see :mod:`sim.constraints`).  Needs ``bonded``.
    active_tol : local relaxation (:mod:`sim.active`): a node moves only while its net
        force exceeds ``active_tol · σ_ref · κ_n`` (σ_ref the RMS stress of the pass's
        fields, κ_n the fan response: the force as a stress, relative to the field's),
        and separation tensors are recomputed only where a fan's stress changed.  0 gives
        the global steps (bit for bit where every node has a force, to rounding
        otherwise; the same crack record); None (the default) runs the global kernels
        themselves.  Passes with a stress rate or a ``bond_length`` always run globally.
    integrator : how the global relaxation integrates each interval: ``"euler"`` (the
        paper: forward-Euler steps of Δt, :func:`sim.relax.relax_steps`),
        ``"chebyshev"`` (damped Runge–Kutta–Chebyshev steps over the same interval,
        :mod:`sim.chebyshev`: about √n force evaluations for n Euler steps; a departure
        in how the flow is integrated, not in the flow) or ``"auto"`` (the default:
        Chebyshev for a pass whose mesh has at least :data:`AUTO_CHEBYSHEV_FACES` faces
        at its start, Euler below).  The local mode (``active_tol``) always steps by
        Euler.
    damping : ε of the Chebyshev steps (larger damps the element-scale stress modes
        more per step and costs more evaluations).
    """

    toughness: float = 0.95
    alpha: float = 0.85
    residual_constant: float = 0.0
    snap_edge_deg: float = 15.0
    snap_crack_deg: float = 25.0
    min_area_fraction: float = 0.02
    relax_time_initial: float = 0.0
    relax_time_per_event: float = 0.1
    max_events: int = 1_000_000
    max_relax_steps: int = 10_000_000
    time_budget_s: float = math.inf
    max_cracks_per_round: int = 64
    min_crack_separation: float = 6.0
    round_band: float = 0.5
    dt_safety: float = 0.9
    reference_edge_length: float | None = None
    bonded: bool = False
    open_boundary: str = "free"
    fixed_hold: str = "all"
    bond_length: float | None = None
    active_tol: float | None = ACTIVE_TOL
    integrator: str = "auto"
    damping: float = DAMPING

    def __post_init__(self):
        def need(ok: bool, name: str, what: str):
            if not ok:
                raise ValueError(f"SimParams.{name}: expected {what}, got {getattr(self, name)!r}")

        need(self.toughness > 0, "toughness", "a positive toughness τ")
        need(0.0 <= self.alpha <= 1.0, "alpha",
             "α in [0, 1] (Eq. 14: α > 1 makes the separation grow without bound)")
        need(self.residual_constant >= 0, "residual_constant", "≥ 0")
        need(0 <= self.snap_edge_deg < 90, "snap_edge_deg", "an angle in [0, 90) degrees")
        need(0 <= self.snap_crack_deg < 90, "snap_crack_deg", "an angle in [0, 90) degrees")
        need(0 < self.min_area_fraction < 0.5, "min_area_fraction", "a fraction in (0, 0.5)")
        need(self.relax_time_initial >= 0, "relax_time_initial", "≥ 0")
        need(self.relax_time_per_event >= 0, "relax_time_per_event", "≥ 0")
        need(self.max_events >= 0, "max_events", "≥ 0")
        need(self.max_relax_steps >= 0, "max_relax_steps", "≥ 0")
        need(self.time_budget_s > 0, "time_budget_s", "> 0 seconds")
        need(self.max_cracks_per_round >= 1, "max_cracks_per_round", "≥ 1")
        need(self.min_crack_separation >= 0, "min_crack_separation", "≥ 0 edge lengths")
        need(0 <= self.round_band <= 1, "round_band", "in [0, 1]")
        need(0 < self.dt_safety <= 1, "dt_safety", "in (0, 1]")
        need(self.reference_edge_length is None or self.reference_edge_length > 0,
             "reference_edge_length", "None or > 0")
        need(self.open_boundary in OPEN_BOUNDARIES, "open_boundary",
             f"one of {list(OPEN_BOUNDARIES)}")
        need(self.fixed_hold in FIXED_HOLDS, "fixed_hold", f"one of {list(FIXED_HOLDS)}")
        need(self.bond_length is None or (self.bond_length > 0 and self.bonded),
             "bond_length", "None, or > 0 edge lengths with bonded = true")
        need(self.active_tol is None or (math.isfinite(self.active_tol) and self.active_tol >= 0),
             "active_tol", "None or a finite tolerance ≥ 0")
        need(self.integrator in INTEGRATORS, "integrator", f"one of {list(INTEGRATORS)}")
        need(math.isfinite(self.damping) and self.damping > 0, "damping", "a finite ε > 0")

    @property
    def policy(self) -> CrackPolicy:
        return CrackPolicy(self.snap_edge_deg, self.snap_crack_deg, self.min_area_fraction)


@dataclass(frozen=True)
class CrackEvent:
    """Passed to ``on_event`` after every crack event.

    Attributes
    ----------
    index : 1-based event number.  time : simulated time (Σ Δt over relaxation steps).
    node : the vertex that cracked.  position : its position (3,).
    normal : crack-plane normal n̂⁺ (3,).  value : its v⁺.
    edges : ids of the crack edges this event added (rows of the crack record).
    pass_index : the pass.
    """

    index: int
    time: float
    node: int
    position: np.ndarray
    normal: np.ndarray
    value: float
    edges: tuple[int, ...]
    pass_index: int


class Simulation:
    """Runs passes of the loop on one :class:`CrackMesh` (keeps counters between them)."""

    def __init__(self, mesh: CrackMesh, seed: int | np.random.Generator = 0):
        self.mesh = mesh
        self.rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self.n_events = 0
        self.n_passes = 0
        self.n_steps = 0
        self.n_evaluations = 0  #: force evaluations of the relaxation (Euler: one per step)
        self.time = 0.0
        self.stop_reason = "not run"
        self._g = np.zeros((0, 3))
        self._blocked: set[int] = set()
        self._projectors = Projectors(False, False)
        self._anchor = 0.0  # substrate shear stiffness k of the pass (SimParams.bond_length)
        self._local: LocalRelaxation | None = None
        self._cheb: ChebyshevRelaxation | None = None
        self._sep_threshold = -math.inf  # local v⁺ are exact above this (sim.active)
        self._chunk_state: _chunks.Chunks | None = None

    # -- kernels on the live arrays
    def _zeroed(self) -> np.ndarray:
        """Nodes whose net force is zeroed: the fixed ones, unless the pass holds fixed
        nodes along the boundary only (then their projectors do it)."""
        m = self.mesh
        if self._projectors.hold_along:
            return np.zeros(m.n_vertices, bool)
        return m.fixed

    def _chunks(self) -> _chunks.Chunks | None:
        """The face chunks of the current mesh state (:mod:`sim.chunks`), updated from the
        mesh's last change or rebuilt; None (the one-thread kernels) for a mesh of one
        chunk, or while faces wait for ``update_geometry``."""
        m = self.mesh
        if not _chunks.several_chunks(m.n_faces) or m.dirty_faces:
            return None
        c = self._chunk_state
        if c is not None and c.revision == m.revision - 1 and m.last_update is not None:
            c.update(m, *m.last_update)
        elif c is None or c.revision != m.revision:
            c = self._chunk_state = _chunks.Chunks(m)
        return c

    def _dt(self, safety: float) -> float:
        m = self.mesh
        dt = relax.stable_dt(m.faces, m.W, self._zeroed(), m.n_vertices, safety)
        # the substrate adds k to every eigenvalue of P K P: λ_max + k ≤ 2 safety / (1.1 Δt)
        return 1.0 / (1.0 / dt + 1.1 * self._anchor / (2.0 * safety)) if self._anchor else dt

    def _sync(self) -> None:
        """Hand the vertices whose faces changed (``update_geometry``) to the local
        state and the projectors."""
        m = self.mesh
        if m.changed_vertices:
            verts = np.fromiter(m.changed_vertices, np.int64)
            if self._local is not None:
                self._local.mesh_changed(verts)
            self._projectors.update(m)
            m.changed_vertices.clear()

    def _bound(self) -> float:
        """Gershgorin bound on λ_max(K) (kept per node by the local state)."""
        m = self.mesh
        if self._local is not None:
            self._sync()
            return self._local.bound(self._zeroed())
        c = self._chunks()
        if c is not None:
            return c.bound(self._zeroed())
        return relax.gershgorin_bound(m.faces, m.W, self._zeroed(), m.n_vertices)

    def relax(self, n_steps: int, dt: float, with_rate: bool) -> None:
        m = self.mesh
        if n_steps <= 0:
            return
        if with_rate:
            self._local = None  # a rate changes the stress everywhere: global from here
        if self._local is not None:
            self._sync()
            self._local.relax(n_steps, dt, self._zeroed(), self._projectors.update(m),
                              m.displacement)
            self.n_evaluations += n_steps
            self.n_steps += n_steps
            self.time += n_steps * dt
            return
        proj = self._projectors.update(m)
        rate = m.rate if with_rate else None
        if self._cheb is not None:
            self.n_evaluations += self._cheb.relax(n_steps, dt, self._zeroed(), proj,
                                                   m.displacement, rate, self._anchor,
                                                   self._chunks())
        else:
            if self._g.shape[0] < m.n_vertices:
                self._g = np.zeros((max(m.n_vertices, 2 * self._g.shape[0]), 3))
            relax.relax_steps(m.faces, m.W, m.stress, self._zeroed(), m.n_vertices, dt,
                              n_steps, rate, self._g, m.displacement, proj, self._anchor,
                              self._chunks())
            self.n_evaluations += n_steps
        self.n_steps += n_steps
        self.time += n_steps * dt

    def separation(self, face_scale: np.ndarray | None = None, threshold: float = -math.inf
                   ) -> tuple[np.ndarray, np.ndarray]:
        """(ζ packed (N, 6), v⁺ (N,)) for the current state (Eq. 3, normalised).

        ``v⁺`` is exact where it may exceed ``threshold`` (see
        :func:`sim.separation.separation_tensors`).
        """
        m = self.mesh
        if face_scale is not None and np.shape(face_scale) != (m.n_faces,):
            raise ValueError(f"face_scale: expected shape ({m.n_faces},), "
                             f"got {np.shape(face_scale)}")
        if self._local is not None:
            self._sync()
            if threshold < self._sep_threshold:  # stored bounds may not be exact enough
                self._local.invalidate()
            self._sep_threshold = max(self._sep_threshold, threshold)
            return self._local.separation(face_scale, threshold)
        zeta = np.empty((m.n_vertices, 6))
        lam = np.empty(m.n_vertices)
        separation.separation(m.faces, m.W, m.stress, m.n_vertices, m.kappa, face_scale,
                              m.residual, zeta, lam, threshold, self._chunks())
        return zeta, lam

    # -- one pass
    def run(self, params: SimParams, fields: Sequence[StressField] = (),
            on_event: Callable[[CrackEvent], None] | None = None, *,
            reset_stress: bool = False) -> str:
        """Run one pass of the loop; returns the stop reason (also ``self.stop_reason``).

        Passes run one after another on the same cracked mesh (Fig. 9); each gets the next
        pass index, recorded with its crack edges.  The fields' initial stress is added to
        the stress left by earlier passes, or replaces it with ``reset_stress``; their
        stress rates and separation scales replace those of earlier passes.
        """
        m = self.mesh
        t0 = _time.perf_counter()
        pass_index = self.n_passes
        self.n_passes += 1
        m.update_geometry()
        self._projectors = Projectors(params.bonded, params.open_boundary == "symmetric",
                                      params.fixed_hold == "along")
        if reset_stress:
            m.stress[:] = 0.0
        m.rate[:] = 0.0
        m.separation_scale[:] = 1.0
        for fld in fields:
            s0 = fld.initial_stress(m, self.rng)
            if s0 is not None:
                m.stress[:] += _checked(s0, m.n_faces, type(fld).__name__, "initial_stress")
            r = fld.stress_rate(m, self.rng)
            if r is not None:
                m.rate[:] += _checked(r, m.n_faces, type(fld).__name__, "stress_rate")
            sc = fld.separation_scale(m, self.rng)
            if sc is not None:
                sc = np.asarray(sc, dtype=np.float64)
                if sc.shape != (m.n_faces,) or not np.all(np.isfinite(sc)) or sc.min() < 0:
                    raise ValueError(f"{type(fld).__name__}.separation_scale: expected "
                                     f"({m.n_faces},) finite values ≥ 0")
                m.separation_scale[:] *= sc
        with_rate = bool(np.any(m.rate))
        scaled = bool(np.any(m.separation_scale != 1.0))
        ratio = 1.0
        if params.reference_edge_length is not None:
            ratio = params.reference_edge_length / m.mean_edge_length
        self._anchor = 0.0 if params.bond_length is None else \
            1.0 / (params.bond_length * ratio) ** 2
        dt = self._dt0 = self._dt(params.dt_safety)
        self._chunk_state = None  # a new pass: chunks sized for its mesh
        self._local = None
        self._cheb = None
        # a rate changes every element each step, and the substrate anchor of a bonded
        # layer (bond_length) is not in the local kernels: both run globally
        if params.active_tol is not None and not with_rate and not self._anchor:
            self._local = LocalRelaxation(m, params.active_tol, _stress_scale(m, params))
            self._sep_threshold = -math.inf
        elif resolve_integrator(params.integrator, m.n_faces) == "chebyshev":
            self._cheb = ChebyshevRelaxation(m, params.damping)
        self._bound0 = self._bound()
        t_event = params.relax_time_per_event * ratio
        t_idle = max(params.relax_time_per_event, dt) * ratio * ratio
        # Waiting for a stress rate to fail a node stops once the rate has added STALL_TAUS
        # toughnesses everywhere with no event: what still does not crack is blocked (its
        # fan cannot be split, e.g. a shattered tile) and would idle until max_relax_steps.
        r = m.rate
        peak_rate = float(np.sqrt((r[:, 0] ** 2 + r[:, 1] ** 2 + 2 * r[:, 2] ** 2).max())) \
            if with_rate and m.n_faces else 0.0
        stall = STALL_TAUS * params.toughness / peak_rate if peak_rate > 0 else math.inf
        idle = 0.0
        self._steps_left = params.max_relax_steps
        self._relax_for(params.relax_time_initial * ratio * ratio, dt, with_rate)
        sep = params.min_crack_separation * m.mean_edge_length
        events = 0
        while True:
            if events >= params.max_events:
                return self._stop("max_events")
            if self._steps_left <= 0:
                return self._stop("max_relax_steps")
            if _time.perf_counter() - t0 > params.time_budget_s:
                return self._stop("time_budget")
            zeta, lam = self.separation(m.separation_scale if scaled else None,
                                         params.toughness)
            order = self._queue(lam, params)
            if order.size == 0:
                if not with_rate:
                    return self._stop("relaxed")
                if idle >= stall:
                    return self._stop("stalled")
                self._relax_for(t_idle, dt, with_rate)
                idle += t_idle
                continue
            picked = 0
            picked_pos = np.empty((0, 3))
            for v in order:
                v = int(v)
                if picked >= params.max_cracks_per_round or events >= params.max_events:
                    break
                if picked and np.min(np.linalg.norm(  # min image: tiles (sim.periodic)
                        min_image(picked_pos - m.positions[v], m.period), axis=1)) < sep:
                    continue
                if any(f in m.dirty_faces for f in m.vf[v]):
                    continue  # its fan changed this round: its ζ is stale
                normal = separation.sym3_eigenvector(zeta[v], lam[v])
                excess = float(lam[v] - params.toughness + params.residual_constant)
                out = crack_node(m, v, normal, excess, params.alpha, params.policy,
                                 self.n_events + 1, self.time, pass_index)
                if out is None:
                    self._blocked.add(v)
                    continue
                picked += 1
                picked_pos = np.vstack([picked_pos, m.positions[v]])
                self.n_events += 1
                events += 1
                if on_event is not None:
                    on_event(CrackEvent(self.n_events, self.time, v, m.positions[v].copy(),
                                        normal, float(lam[v]), tuple(out.edges),
                                        pass_index))
            if self._blocked and m.dirty_faces:  # cracks changed these fans: let them retry
                touched = m.faces[np.fromiter(m.dirty_faces, np.int64)]
                self._blocked.difference_update(np.unique(touched).tolist())
            if m.update_geometry():
                # cracking may stiffen the mesh (clamped slivers): shrink Δt if the
                # guaranteed bound rose above its value at the start of the pass
                bound = self._bound()
                dt = self._dt0 * min(1.0, self._bound0 / bound) if bound > 0 else self._dt0
            if picked:
                idle = 0.0
            self._relax_for(t_event * max(picked, 1), dt, with_rate)

    def _queue(self, lam: np.ndarray, params: SimParams) -> np.ndarray:
        """Failing nodes (v⁺ > τ, not blocked) in the round band, by decreasing v⁺."""
        cand = np.nonzero(lam > params.toughness)[0]
        if self._blocked and cand.size:
            cand = cand[~np.isin(cand, np.fromiter(self._blocked, np.int64))]
        if cand.size == 0:
            return cand
        # the band first: early in a mud run nearly every node fails, few are in the band
        lc = lam[cand]
        sel = cand[lc >= params.toughness + params.round_band * (lc.max() - params.toughness)]
        return sel[np.lexsort((sel, -lam[sel]))]

    def _relax_for(self, duration: float, dt: float, with_rate: bool) -> None:
        n = min(int(math.ceil(duration / dt - 1e-9)), self._steps_left) if duration > 0 else 0
        self._steps_left -= n
        self.relax(n, dt, with_rate)

    def _stop(self, reason: str) -> str:
        self.stop_reason = reason
        return reason

    def result(self) -> SimResult:
        return self.mesh.result(n_events=self.n_events, n_relax_steps=self.n_steps,
                                sim_time=self.time, stop_reason=self.stop_reason)


def resolve_integrator(integrator: str, n_faces: int) -> str:
    """``"euler"`` or ``"chebyshev"``: what ``SimParams.integrator`` means for a pass on a
    mesh of ``n_faces`` faces (``"auto"``: :data:`AUTO_CHEBYSHEV_FACES`)."""
    if integrator != "auto":
        return integrator
    return "chebyshev" if n_faces >= AUTO_CHEBYSHEV_FACES else "euler"


def _stress_scale(m: CrackMesh, params: SimParams) -> float:
    """σ_ref of :mod:`sim.active`: area-weighted RMS of ``|σ|_F`` (τ if that is 0)."""
    s, a = m.stress, m.area
    ms = float(np.sum(a * (s[:, 0] ** 2 + s[:, 1] ** 2 + 2.0 * s[:, 2] ** 2)) / np.sum(a))
    return math.sqrt(ms) if ms > 0 else params.toughness


def _checked(a, m: int, who: str, what: str) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    if a.shape != (m, 3):
        raise ValueError(f"{who}.{what}: expected a packed stress array of shape ({m}, 3), "
                         f"got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{who}.{what}: expected finite stresses, found NaN or inf")
    return a


def simulate(mesh: CrackMesh, params: SimParams = SimParams(),
             fields: Sequence[StressField] = (), *, seed: int | np.random.Generator = 0,
             on_event: Callable[[CrackEvent], None] | None = None) -> SimResult:
    """Crack ``mesh`` in place with one pass and return the result (the public entry point).

    Parameters
    ----------
    mesh : the mesh to crack (modified in place).
    params : settings of the pass.
    fields : stress fields contributing initial stress and stress rates (§4.2).
    seed : seed or generator for every random choice of the run (deterministic).
    on_event : called after every crack event with a :class:`CrackEvent`.
    """
    sim = Simulation(mesh, seed)
    sim.run(params, fields, on_event)
    return sim.result()
