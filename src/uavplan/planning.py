"""The wiring of a team plan: query -> planner -> candidates -> decider -> repair -> plan.

``plan_team`` is to uavplan what ``minimize`` is to pymoo: it builds the query from the
scenario, hands it to a planner (:mod:`uavplan.planners`), costs and shortcuts the
candidates (:mod:`uavplan.candidates`), lets the coordination decider choose the ETA and
the speeds (:mod:`uavplan.coordination`), repairs conflicts when the planner asks for it
(:mod:`uavplan.repair`), flies each choice at its timing (:mod:`uavplan.flight`: corners
at the radius of the speed, holding loops) and wraps the answer in a
:class:`~uavplan.results.TeamPlan`.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from . import separation
from .candidates import CandidateSets, make_candidate
from .coordination import Decision, decide, team_conflicts
from .flight import FlownPath, Timing, TurnLimit, envelope, verdict
from .mesh import Mesh, turn_steps
from .planners import Planner, PlannerResult, Query, make_planner
from .repair import Flown, repair_conflicts, separate_in_space_time, stand_ins
from .results import TeamPlan, UavPlan
from .scenario import Scenario, Uav
from .smoothing import flown_cost
from .statuses import PlannerStatus, PlanStatus
from .stop import within
from .threats import segment_threat_cost

__all__ = ["Departure", "plan_team", "make_candidate"]


@dataclass(frozen=True)
class Departure:
    """Where and when a UAV's next plan begins.

    ``node`` is the mesh node the planner starts from and ``heading`` the direction of the
    move that reached it (-1: free). ``prefix_km`` are the points the UAV flies through
    before it reaches ``node`` (its exact start when that is not a node, or, when
    replanning, the point where it leaves its old trajectory and the old corners up to
    the divert node); ``offset_s`` is the mission time at which it is at the first of them.
    ``before`` is the motion it flies until then (:mod:`uavplan.separation`: replanning,
    the rest of its old leg), which the space-time deconfliction keeps the others clear of.
    """

    node: int
    heading: int = -1
    prefix_km: tuple[tuple[float, float], ...] = ()
    offset_s: float = 0.0
    before: np.ndarray | None = None


#: Chords a holding circle is checked against the threats with.
HOLD_SAMPLES = 72


def _held_trajectory(mesh: Mesh, flight: FlownPath, timing: Timing, avoid_km=None,
                     within_km: float = 0.0) -> tuple:
    """The trajectory of a UAV that flies ``flight`` with the holding loops of ``timing``
    first, and which way round: counter-clockwise unless the clockwise circle crosses less
    threat (Eq. 2, the mesh's threats), or, with ``avoid_km`` (points: the other UAVs'
    starts) and as much threat either way, unless the clockwise circle keeps farther from
    the nearest of those points within ``within_km`` of a circle. Returns ``(trajectory,
    clockwise, threat of one loop)``."""
    best = None
    for clockwise in (False, True):
        traj = flight.trajectory(timing, clockwise)
        pts = traj.at(np.linspace(0.0, 2.0 * np.pi * timing.hold_radius_km, HOLD_SAMPLES + 1))
        threat = float(segment_threat_cost(pts[:-1], pts[1:], mesh.threats).sum())
        gap = 0.0
        if avoid_km is not None and len(avoid_km):
            near = float(np.hypot(*(pts[:, None, :] - avoid_km[None]).transpose(2, 0, 1)).min())
            gap = -min(near, within_km)
        if best is None or (threat, gap) < (best[2], best[3]):
            best = (traj, clockwise, threat, gap)
    return best[:3]


def _planner_of(scenario: Scenario, algorithm: str | None, planner, colonies) -> Planner:
    if colonies is not None:
        warnings.warn("plan_team(colonies=...) is deprecated; pass planner=... (AntColonies "
                      "is a planner)", DeprecationWarning, stacklevel=3)
        return colonies
    if planner is not None:
        return planner
    return make_planner(algorithm or scenario.planner.algorithm, scenario.planner)


class _Flights:
    """The trajectory each UAV flies under a decision: its chosen candidate's flight at its
    timing, holding loops first (on the side that crosses less threat, then, where that
    does not decide, the side that keeps farther from ``avoid_km[i]``, the other UAVs'
    starts, where one is within ``within_km`` of a circle). Memoised: the
    space-time repair asks again for the same choices."""

    def __init__(self, mesh: Mesh, avoid_km=None, within_km: float = 0.0) -> None:
        self.mesh, self.avoid_km, self.within_km = mesh, avoid_km, within_km
        self._memo: dict = {}

    def __call__(self, i: int, candidate, timing: Timing) -> tuple:
        """``(trajectory, hold, threat of one loop)`` of UAV ``i`` flying ``candidate``;
        ``hold`` is ``(loops, radius, clockwise)`` or ``None``."""
        key = (i, candidate, timing)
        if key not in self._memo:
            flight = candidate.flight
            if timing.hold_loops:
                avoid = None if self.avoid_km is None else self.avoid_km[i]
                traj, clockwise, threat = _held_trajectory(self.mesh, flight, timing, avoid,
                                                           self.within_km)
                hold = (timing.hold_loops, timing.hold_radius_km, clockwise)
            else:
                traj, hold, threat = flight.trajectory(timing), None, 0.0
            self._memo[key] = (traj, hold, threat)
        return self._memo[key]


def _uav_plans(mesh, uavs, departures, cands, decision: Decision, found: PlannerResult,
               notes: list[str], flights: _Flights, tables=None) -> list[UavPlan]:
    """Each UAV's plan from the decision: its status, its flown trajectory (holding loops,
    on the side that crosses less threat, then the chosen path with corners at the radius
    of its speed), its timing (and ``tables[i]``, its timetable, where it has one), and
    what that trajectory costs and asks of the aircraft."""
    timed_out = found.status == PlannerStatus.TIMEOUT
    plans = []
    for i, u in enumerate(uavs):
        a = decision.choice[i]
        status = decision.status
        chosen = cands[i][a] if a is not None else (cands[i][0] if cands[i] else None)
        if not cands[i]:
            status = PlanStatus.INFEASIBLE
        elif status == PlanStatus.HOLD and decision.hold[i] is None:
            status = PlanStatus.OK
        elif timed_out and status == PlanStatus.OK:
            status = PlanStatus.TIMEOUT
        traj = None
        hold = None
        timing = decision.timing[i]
        if chosen is not None:
            traj = chosen.trajectory
            if timing is not None and a is not None:
                traj, hold, threat = flights(i, chosen, timing)
                if threat > 0:
                    notes.append(f"{u.id}: its holding loop passes through a threat either "
                                 "way round")
        speed = decision.speed_mps[i]
        shape = judged = None
        if traj is not None and speed:
            limit = TurnLimit.of(u)
            shape = envelope(traj, speed)
            judged = verdict(traj, speed, limit, mesh.threats)
            # without a bank limit the radius is the smoother's setting, as it always was
            if not judged.flyable and limit.speed_dependent and status in (
                    PlanStatus.OK, PlanStatus.HOLD, PlanStatus.TIMEOUT):
                status = PlanStatus.UNFLYABLE
        if decision.eta_s is not None or traj is None or not speed:
            arrival = decision.eta_s
        else:
            arrival = departures[i].offset_s + traj.length_km * 1000.0 / speed
        table = tables[i] if tables is not None else None
        plans.append(
            UavPlan(
                id=u.id,
                status=status,
                chosen=chosen,
                candidates=tuple(cands[i]),
                speed_mps=speed,
                arrival_s=arrival,
                departure_s=departures[i].offset_s,
                trajectory=traj,
                hold=hold,
                windows_s=decision.windows[i],
                start_heading=departures[i].heading,
                speed_range_mps=tuple(u.speed_mps),
                dead_ants=found.dead_ants[i],
                flown_cost=flown_cost(traj, mesh) if traj is not None else None,
                envelope=shape,
                verdict=judged,
                timetable=table if table is not None and table.changes else None,
            )
        )
    return plans


def _team_status(decision: Decision, plans: list[UavPlan], timed_out: bool) -> PlanStatus:
    """The team's status: the decider's (holding loops count as ok), then infeasible if a
    UAV has no path, then unflyable if a UAV cannot fly its trajectory, then timeout if the
    planner ran out of time."""
    status = PlanStatus(decision.status)
    if status == PlanStatus.HOLD:
        status = PlanStatus.OK
    if any(u.status == PlanStatus.INFEASIBLE for u in plans):
        status = PlanStatus.INFEASIBLE
    if status == PlanStatus.OK and any(u.status == PlanStatus.UNFLYABLE for u in plans):
        status = PlanStatus.UNFLYABLE
    if timed_out and status == PlanStatus.OK:
        status = PlanStatus.TIMEOUT
    return status


def _team_notes(decision: Decision, plans: list[UavPlan]) -> list[str]:
    """What the user should know of a team plan: holding loops, paths inside threats and
    UAVs without a path."""
    notes = []
    if decision.status == PlanStatus.HOLD:
        held = [u.id for u in plans if u.hold]
        notes.append(f"no common arrival window: {', '.join(held)} fly holding loops")
    for u in plans:
        if u.chosen is not None and u.chosen.inside_km > 0:
            notes.append(f"{u.id} cannot keep out of every threat: {u.chosen.inside_km:.1f} km "
                         "of its path is inside one")
        if u.status == PlanStatus.INFEASIBLE:
            notes.append(f"{u.id} has no path to its target")
        if u.status == PlanStatus.UNFLYABLE:
            notes.append(_unflyable_note(u))
    return notes


def _unflyable_note(u: UavPlan) -> str:
    """Where a UAV cannot fly its trajectory, and the bank it would need."""
    worst = max(u.verdict.problems, key=lambda p: p.needed_bank_deg)
    x, y = worst.corner_km
    at = f"at ({x:.2f}, {y:.2f}) km"
    if worst.reason == "threat":
        what = (f"{at} its arc cuts into threat {worst.threat}, which the corner keeps out "
                f"of; one that misses it needs {worst.needed_bank_deg:.1f}° of bank at "
                f"{worst.speed_mps:.1f} m/s")
    else:
        what = (f"{at} it turns on {worst.radius_km:.3f} km at {worst.speed_mps:.1f} m/s, "
                f"which needs {worst.needed_bank_deg:.1f}° of bank")
    more = len(u.verdict.problems) - 1
    return (f"{u.id} cannot fly its trajectory: {what}"
            + (f" ({more} more such turn{'s' if more > 1 else ''})" if more else ""))


def plan_team(
    scenario: Scenario,
    mesh: Mesh | None = None,
    *,
    seed: int | None = None,
    algorithm: str | None = None,
    uavs: list[Uav] | None = None,
    departures: list[Departure] | None = None,
    planner: Planner | None = None,
    time_limit_s: float | None = None,
    allow_hold: bool | None = None,
    colonies=None,
) -> TeamPlan:
    """Plan the team: candidate paths, shortcuts, then one ETA and a speed per UAV, and the
    trajectories flown at those speeds.

    Parameters
    ----------
    scenario
        The validated scenario; its ``planner`` block gives the defaults.
    mesh
        A prepared mesh (edge costs included); built from the scenario when omitted.
    seed, algorithm, time_limit_s
        Override the scenario's planner settings (``algorithm``: a name of
        :data:`uavplan.planners.PLANNERS`).
    uavs, departures
        Plan only these UAVs, from these departure states (replanning); by default all
        UAVs from their starts at time 0.
    planner
        The planner to use, with what it learned (the colonies' pheromone: warm start);
        by default a fresh one of ``algorithm``.
    allow_hold
        Whether holding loops may be used (default: the scenario's ``planner.hold``).
    colonies
        Deprecated: ``planner``.
    """
    t0 = time.perf_counter()
    p = scenario.planner
    seed = p.seed if seed is None else seed
    stop = within(time_limit_s if time_limit_s is not None else p.time_limit_s)
    mesh = mesh or Mesh.from_scenario(scenario)
    allow_hold = p.hold if allow_hold is None else allow_hold
    uavs = list(scenario.uavs) if uavs is None else list(uavs)
    if departures is None:
        departures = [Departure(mesh.node_at(*u.start_km), -1, (u.start_km,)) for u in uavs]
    planner = _planner_of(scenario, algorithm, planner, colonies)
    query = Query(
        mesh=mesh,
        ids=tuple(u.id for u in uavs),
        starts=np.array([d.node for d in departures], dtype=np.int64),
        headings=np.array([d.heading for d in departures], dtype=np.int64),
        targets=np.array([mesh.node_at(*u.target_km) for u in uavs], dtype=np.int64),
        turn=turn_steps(p.max_turn_deg),
    )
    found = planner.plan(query, np.random.default_rng(seed), stop)
    cands = CandidateSets(mesh, found.paths, [d.prefix_km for d in departures],
                          [u.target_km for u in uavs], [TurnLimit.of(u) for u in uavs],
                          p.shortcut, [d.heading >= 0 for d in departures])

    nodes = p.deconfliction == "nodes"

    def decide_now(seeds, not_before_s=None, cands=cands) -> Decision:
        options = cands.options()
        # space-time and none: the decider chooses without the shared-node rule
        free = None if nodes else np.zeros((sum(map(len, options)),) * 2, dtype=np.int64)
        return decide(
            options,
            [tuple(u.speed_mps) for u in uavs],
            [u.min_turn_radius_km for u in uavs],
            [d.offset_s for d in departures],
            [int(d.node) for d in departures],
            [int(t) for t in query.targets],
            allow_hold=allow_hold,
            fuel_weight=1.0 - mesh.threat_weight,
            eta=p.eta,
            seeds=seeds,
            conflict_cost=p.conflict_cost,
            conflicts=free,
            not_before_s=not_before_s,
        )

    space_time = p.deconfliction == "space-time"
    starts_km = np.array([d.prefix_km[0] if d.prefix_km else mesh.xy(d.node)
                          for d in departures], dtype=float).reshape(-1, 2)
    avoid = ([np.delete(starts_km, i, axis=0) for i in range(len(uavs))] if space_time
             else None)
    flights = _Flights(mesh, avoid, 2.0 * p.separation_km)
    tables = None
    before = [d.before for d in departures]
    if nodes and p.repair and planner.repairs:
        decision, notes = repair_conflicts(query, cands, decide_now, stop, query.ids)
    elif space_time and p.repair and planner.repairs:
        notes = stand_ins(query, cands, query.ids)
        separated = separate_in_space_time(
            query, cands, lambda later, own: decide_now([], later, own),
            lambda d, own: _flown(d, own, uavs, departures, flights), p.separation_km, stop,
            query.ids, before, p.speed_profiles, found.bounds)
        decision, tables, cands = separated.decision, separated.tables, separated.cands
    else:
        decision, notes = decide_now([]), []
    plans = _uav_plans(mesh, uavs, departures, cands, decision, found, notes, flights, tables)
    timed_out = found.status == PlannerStatus.TIMEOUT
    shared, cross = team_conflicts([u.chosen.nodes for u in plans if u.chosen], mesh.nx)
    checked = separation.check_team(
        [separation.after(d.before, u.motion) for u, d in zip(plans, departures, strict=True)],
        p.separation_km, query.ids)
    violations = checked.violations
    status = _team_status(decision, plans, timed_out)
    if space_time and violations and status == PlanStatus.OK:
        status = PlanStatus.CONFLICT
    return TeamPlan(
        scenario=scenario.name,
        planner=planner.name,
        planner_status=found.status,
        seed=int(seed),
        status=status,
        eta_s=decision.eta_s,
        uavs=tuple(plans),
        shared_nodes=shared,
        crossings=cross,
        min_separation_km=checked.min_separation_km if decision.eta_s is not None else None,
        conflict_pairs=[(uavs[i].id, uavs[j].id, k) for i, j, k in decision.conflicts],
        common_windows_s=decision.common,
        convergence={u.id: list(c) for u, c in zip(uavs, found.convergence, strict=True)},
        plan_s=time.perf_counter() - t0,
        threat_weight=mesh.threat_weight,
        notes=notes + _team_notes(decision, plans) + _conflict_notes(violations, space_time,
                                                                     p.separation_km),
        scenario_data=scenario.model_dump(mode="json"),
        separation_km=p.separation_km,
        violations=violations,
    )


def _flown(decision: Decision, cands, uavs, departures, flights: _Flights) -> list[Flown]:
    """Each UAV's flight under a decision among ``cands``, as the space-time repair sees
    it."""
    out = []
    for i, (u, d) in enumerate(zip(uavs, departures, strict=True)):
        a, timing = decision.choice[i], decision.timing[i]
        if a is None or timing is None:
            out.append(Flown(None, d.offset_s, None, tuple(u.speed_mps)))
            continue
        traj = flights(i, cands[i][a], timing)[0]
        arrival = (decision.eta_s if decision.eta_s is not None
                   else d.offset_s + traj.length_km * 1000.0 / timing.speed_mps)
        out.append(Flown(traj, d.offset_s, arrival, tuple(u.speed_mps), timing,
                         cands[i][a].flight))
    return out


def _conflict_notes(violations, space_time: bool, separation_km: float) -> list[str]:
    """What the user should know of UAVs closer than the separation: one note per pair."""
    pairs: dict = {}
    for v in violations:
        pairs.setdefault(tuple(v.uavs), []).append(v)
    notes = []
    for (a, b), vs in pairs.items():
        worst = min(vs, key=lambda v: v.distance_km)
        x, y = worst.at_km
        notes.append(f"{a} and {b} come within {worst.distance_km:.2f} km of each other "
                     f"(separation {separation_km:g} km) at t = {worst.t_s:.1f} s near "
                     f"({x:.1f}, {y:.1f}) km" + ("" if space_time else
                                                 "; deconfliction is not space-time"))
    return notes
