"""Mission simulation (SPEC §6): flight, sensing, pop-up threats and coordinated replanning.

The mission clock advances in steps of ``dt_s``; tracks are recorded at every step.
Events (a threat update, a detection) happen at their exact times inside a step: a
detection is located by bisection at the instant a UAV comes within ``sensor_range_km``
of a pop-up's edge. New information that makes any UAV's remaining trajectory enter a
threat makes the whole team replan:

1. the mesh's edge costs are updated for the edges the threat reaches;
2. each flying UAV finishes the piece of trajectory it is on (an arc is flown to its
   end, so the new trajectory starts tangent to the old one) and keeps to its old path up
   to its *divert node*, the next node of its path outside every known threat and at
   least half a mesh step ahead;
3. the colonies plan from the divert nodes (with the heading the UAV has there) to the
   targets, warm-started from the previous pheromone, within a deadline (the time the
   first UAV needs to reach its divert node), and the decider picks a new mission-clock
   ETA and new speeds.

A UAV whose replanning fails keeps its old plan and the mission file says why.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .aco import AntColonies
from .mesh import Mesh
from .planning import Departure, plan_team
from .results import MISSION_FORMAT, TeamPlan, json_ready
from .scenario import Scenario
from .smoothing import Trajectory
from .threats import ThreatDisc, segment_threat_cost

__all__ = ["Event", "Mission", "simulate", "MIN_REPLAN_S"]

#: The shortest replanning deadline (s); the deadline is otherwise the time the first UAV
#: needs to reach its divert node.
MIN_REPLAN_S = 0.05


@dataclass(frozen=True)
class Event:
    """One line of the mission timeline (SPEC §10)."""

    t_s: float
    kind: str  # detect | update | replan | arrive | abort
    uav: str | None = None
    threat: int | None = None
    eta_s: float | None = None
    compute_s: float | None = None
    detail: str = ""


@dataclass
class _Leg:
    """A stretch of flight: ``trajectory`` from arc length 0 at ``t0_s`` at ``speed_mps``."""

    t0_s: float
    trajectory: Trajectory
    speed_mps: float
    nodes: np.ndarray  # the plan's mesh nodes
    waypoints_km: np.ndarray
    heading0: int  # heading into nodes[0] (-1 unknown)

    def s_at(self, t_s):
        return self.speed_mps * (np.asarray(t_s, dtype=float) - self.t0_s) / 1000.0

    @property
    def end_s(self) -> float:
        return self.t0_s + self.trajectory.length_km * 1000.0 / self.speed_mps


@dataclass
class _Uav:
    id: str
    legs: list[_Leg]
    track: list[list[float]] = field(default_factory=list)
    arrival_s: float | None = None
    aborted: bool = False

    def leg_at(self, t: float) -> _Leg:
        for leg in reversed(self.legs):
            if leg.t0_s <= t + 1e-12:
                return leg
        return self.legs[0]

    def position(self, t: float) -> np.ndarray:
        leg = self.leg_at(t)
        return leg.trajectory.at(leg.s_at(t))

    @property
    def flying(self) -> bool:
        return self.arrival_s is None and not self.aborted


@dataclass(frozen=True, eq=False)
class Mission:
    """A simulated mission: the plans, the timeline and what each UAV flew."""

    scenario: Scenario
    seed: int
    plans: list[tuple[float, str, TeamPlan]]  # (time, cause, plan)
    events: list[Event]
    uavs: list[dict]
    threats: list[dict]
    arrival_spread_s: float | None
    min_separation_km: float | None
    simulate_s: float
    status: str
    flights: dict = field(default_factory=dict, repr=False)  # id -> flight, for position()

    @property
    def replans(self) -> int:
        return len(self.plans) - 1

    def position(self, uav_id: str, t_s: float) -> np.ndarray:
        """Where a UAV was at mission time ``t_s`` (km), from its flown trajectories."""
        return self.flights[uav_id].position(t_s)

    def to_dict(self) -> dict:
        """SPEC §10's JSON form."""
        plans = []
        for k, (t, cause, plan) in enumerate(self.plans):
            d = plan.to_dict(include_scenario=False)
            d.update({"t_s": t, "cause": cause, "replan": k})
            plans.append(d)
        return json_ready({
            "format": MISSION_FORMAT,
            "scenario": self.scenario.name,
            "seed": self.seed,
            "status": self.status,
            "plans": plans,
            "events": [e.__dict__ for e in self.events],
            "uavs": self.uavs,
            "threats": self.threats,
            "arrival_spread_s": self.arrival_spread_s,
            "min_separation_km": self.min_separation_km,
            "timing": {
                "simulate_s": self.simulate_s,
                "replan_s": [e.compute_s for e in self.events if e.kind == "replan"],
            },
            "scenario_data": self.scenario.model_dump(mode="json"),
        })


def _disc(t) -> ThreatDisc:
    return ThreatDisc(float(t.center_km[0]), float(t.center_km[1]), float(t.radius_km),
                      float(t.grade))


class _World:
    """True threats (all of them, as they are now) and what the team knows."""

    def __init__(self, scenario: Scenario, mesh: Mesh):
        self.n_known = len(scenario.threats)
        self.discs = [_disc(t) for t in scenario.all_threats()]
        self.appears = [0.0] * self.n_known + [p.appears_at_s for p in scenario.popup_threats]
        self.known_since: list[float | None] = [0.0] * self.n_known + [None] * len(
            scenario.popup_threats)
        self.mesh_index = {k: k for k in range(self.n_known)}  # threat -> index in mesh
        self.history = [[] for _ in self.discs]
        # (from time, disc) of every threat as it really is, for the threat flown
        self.versions = [[(self.appears[k], d)] for k, d in enumerate(self.discs)]
        self.mesh = mesh

    def learn(self, k: int, t: float) -> None:
        """Threat ``k`` becomes known (or its change is shared): update the mesh."""
        if self.known_since[k] is None:
            self.known_since[k] = t
            self.mesh_index[k] = len(self.mesh.threats)
            self.mesh.set_threat(None, self.discs[k])
        else:
            self.mesh.set_threat(self.mesh_index[k], self.discs[k])

    def change(self, k: int, t: float, disc: ThreatDisc) -> None:
        """Threat ``k`` really changes at ``t`` (known to the team or not)."""
        self.discs[k] = disc
        self.versions[k].append((t, disc))
        self.history[k].append({"t_s": t, "radius_km": disc.radius_km, "grade": disc.grade})


def _inside(points: np.ndarray, disc: ThreatDisc) -> np.ndarray:
    return np.hypot(points[..., 0] - disc.x_km, points[..., 1] - disc.y_km) < disc.radius_km


def _remaining(uav: _Uav, t: float, step_km: float = 0.1) -> np.ndarray:
    leg = uav.leg_at(t)
    s0 = float(leg.s_at(t))
    length = leg.trajectory.length_km
    n = max(int(math.ceil((length - s0) / step_km)), 1)
    return leg.trajectory.at(np.linspace(s0, length, n + 1))


def _departure(uav: _Uav, t: float, mesh: Mesh) -> tuple[Departure, float]:
    """Where UAV's new plan begins if the team replans at ``t``: (departure, switch time)."""
    leg = uav.leg_at(t)
    traj = leg.trajectory
    s = float(np.clip(leg.s_at(t), 0.0, traj.length_km))
    k = int(np.clip(np.searchsorted(traj.cum_km, s, side="right") - 1, 0, len(traj.pieces) - 1))
    if traj.pieces[k, 0] == 1:  # on an arc: fly it to its end, where a line begins
        s = float(traj.cum_km[k + 1])
    t_sw = leg.t0_s + s * 1000.0 / leg.speed_mps
    p_sw = traj.at(s)
    # where p_sw lies along the waypoint polyline
    wp = leg.waypoints_km
    seg = np.diff(wp, axis=0)
    seg_len = np.hypot(*seg.T)
    rel = p_sw - wp[:-1]
    u = np.clip(np.sum(rel * seg, axis=1) / np.maximum(seg_len**2, 1e-300), 0.0, 1.0)
    dist = np.hypot(*(wp[:-1] + u[:, None] * seg - p_sw).T)
    j = int(np.argmin(dist))
    along = np.concatenate([[0.0], np.cumsum(seg_len)])
    pos = along[j] + u[j] * seg_len[j]
    # the plan's nodes ahead of p_sw, and the first of them outside every known threat
    node_pts = mesh.xy(leg.nodes)
    first = len(wp) - len(leg.nodes) - (0 if np.allclose(wp[-1], node_pts[-1]) else 1)
    # at least half a mesh step ahead, so that there is time to replan on the way
    ahead = [i for i in range(len(leg.nodes)) if along[first + i] > pos + 0.5 * mesh.spacing_km]
    if not ahead:
        ahead = [len(leg.nodes) - 1]
    inside = mesh.in_threat(node_pts[ahead, 0], node_pts[ahead, 1])
    i = ahead[int(np.argmin(inside))] if not inside.all() else ahead[0]
    node = int(leg.nodes[i])
    heading = mesh.direction(int(leg.nodes[i - 1]), node) if i > 0 else leg.heading0
    prefix = [tuple(p_sw)] + [tuple(q) for q in wp[j + 1 : first + i]]
    # when the UAV reaches the divert node on its old route: the replanning deadline
    reach_s = t_sw + (along[first + i] - pos) * 1000.0 / leg.speed_mps
    return Departure(node, heading, tuple(prefix), t_sw), reach_s


def simulate(
    scenario: Scenario,
    *,
    seed: int | None = None,
    algorithm: str | None = None,
    warm_start: bool = True,
    replan: bool = True,
    progress=None,
    mesh: Mesh | None = None,
) -> Mission:
    """Fly the scenario's mission: pre-plan, then fly, sense and replan until all arrive.

    Parameters
    ----------
    scenario
        The validated scenario (pop-ups, threat updates and ``simulation`` settings).
    seed, algorithm
        Override the scenario's planner settings; replan ``k`` uses ``seed + k``.
    warm_start
        Keep the colonies' pheromone between plans (OMPL's ``clear_query``).
    replan
        ``False`` flies the pre-plan whatever is detected (a baseline for comparisons).
    progress
        Called as ``progress(t_s, eta_s)`` after every step, for progress bars.
    mesh
        The scenario's prepared mesh (``Mesh.from_scenario(scenario)``: known threats,
        edge costs), to save building it; the mission adds what it learns to a copy, so
        ``mesh`` is left as it is. Built from the scenario when omitted.
    """
    t_start = time.perf_counter()
    seed = scenario.planner.seed if seed is None else seed
    algorithm = algorithm or scenario.planner.algorithm
    dt = scenario.simulation.dt_s
    sensor = scenario.simulation.sensor_range_km
    mesh = Mesh.from_scenario(scenario) if mesh is None else mesh.copy()
    world = _World(scenario, mesh)
    by_id = {u.id: u for u in scenario.uavs}
    colonies = AntColonies.from_planner(scenario.planner, max_min=algorithm != "ant-system")
    events: list[Event] = []

    pre = plan_team(scenario, mesh, seed=seed, algorithm=algorithm,
                    colonies=colonies if warm_start else None)
    plans: list[tuple[float, str, TeamPlan]] = [(0.0, "preplan", pre)]
    uavs: list[_Uav] = []
    for u in pre.uavs:
        if u.trajectory is None or not u.speed_mps:
            state = _Uav(u.id, [_Leg(0.0, _still(by_id[u.id].start_km), 1.0,
                                     np.array([mesh.node_at(*by_id[u.id].start_km)]),
                                     np.array([by_id[u.id].start_km]), -1)])
            state.aborted = True
            events.append(Event(0.0, "abort", u.id, None, None, None,
                                f"no plan at the start: {u.status}"))
        else:
            state = _Uav(u.id, [_Leg(u.departure_s, u.trajectory, u.speed_mps,
                                     u.chosen.nodes, u.chosen.waypoints_km, u.start_heading)])
        uavs.append(state)
    eta = pre.eta_s
    limit = scenario.simulation.max_time_s or 3.0 * (eta or 0.0) + 600.0

    for state in uavs:
        state.track.append([0.0, *map(float, state.position(0.0)), state.legs[0].speed_mps])

    def team_replan(t: float, cause: str, hit: list[int]) -> None:
        nonlocal eta
        flying = [x for x in uavs if x.flying]
        if not flying:
            return
        deps = [_departure(x, t, mesh) for x in flying]
        # the plan must be ready before the first UAV reaches its divert node
        budget = max(min(r for _, r in deps) - t, MIN_REPLAN_S)
        if scenario.planner.time_limit_s is not None:
            budget = min(budget, scenario.planner.time_limit_s)
        tic = time.perf_counter()
        plan = plan_team(
            scenario, mesh, seed=seed + len(plans), algorithm=algorithm,
            uavs=[by_id[x.id] for x in flying], departures=[d for d, _ in deps],
            colonies=colonies if warm_start else None, time_limit_s=budget,
        )
        compute = time.perf_counter() - tic
        plans.append((t, cause, plan))
        for x, (dep, _), up in zip(flying, deps, plan.uavs, strict=True):
            if up.trajectory is None or up.speed_mps is None:
                events.append(Event(t, "replan", x.id, hit[0], None, None,
                                    f"replanning failed ({up.status}); keeps its old plan"))
                continue
            x.legs = [leg for leg in x.legs if leg.t0_s <= t + 1e-12]
            x.legs.append(_Leg(dep.offset_s, up.trajectory, up.speed_mps, up.chosen.nodes,
                               up.chosen.waypoints_km, dep.heading))
        detail = (f"{cause} of threat{'s' if len(hit) > 1 else ''} "
                  f"{', '.join(map(str, hit))}: team replans, status {plan.status}")
        inside = [x.id for x in flying if mesh.in_threat(*x.position(t))]
        if inside:
            detail += f"; {', '.join(inside)} inside a threat, diverted to the first safe node"
        target_hit = [x.id for x in flying if mesh.in_threat(*by_id[x.id].target_km)]
        if target_hit:
            detail += f"; target of {', '.join(target_hit)} inside a threat"
        if plan.status == "no_simultaneous_arrival":
            detail += "; simultaneous arrival impossible, each UAV arrives as close as it can"
        if plan.eta_s is not None:
            eta = plan.eta_s
        events.append(Event(t, "replan", None, hit[0], plan.eta_s, compute, detail))

    def inform(t: float, k: int, kind: str) -> None:
        """Share threat ``k``'s news with the team; replan if a remaining path is hit."""
        world.learn(k, t)
        d = world.discs[k]
        events.append(Event(t, kind, None, k, None, None,
                            f"threat {k} at ({d.x_km:g}, {d.y_km:g}) radius {d.radius_km:g} km "
                            f"grade {d.grade:g}"))
        pending[k] = "popup" if kind == "detect" else "update"
        if t >= last_replan + interval:
            act(t)

    def act(t: float) -> None:
        """Replan now if the pending news makes any remaining path enter a threat."""
        news = dict(pending)
        pending.clear()
        hit = [k for k in news
               if any(x.flying and _inside(_remaining(x, t), world.discs[k]).any()
                      for x in uavs)]
        if hit and replan:
            nonlocal last_replan
            last_replan = t
            team_replan(t, news[hit[0]], hit)

    pending: dict[int, str] = {}
    interval = scenario.simulation.replan_interval_s
    last_replan = -math.inf

    updates = sorted(scenario.threat_updates, key=lambda u: u.at_s)
    n_upd = 0
    t = 0.0
    while any(x.flying for x in uavs):
        t_next = t + dt
        tau = t
        while True:
            # the earliest event in (tau, t_next]: a threat update or a detection
            best: tuple[float, str, int] | None = None
            if n_upd < len(updates) and updates[n_upd].at_s <= t_next:
                best = (max(updates[n_upd].at_s, tau), "update", n_upd)
            if pending and last_replan + interval <= t_next:
                t_due = max(last_replan + interval, tau)
                if best is None or t_due < best[0]:
                    best = (t_due, "due", -1)
            for k in range(world.n_known, len(world.discs)):
                if world.known_since[k] is not None:
                    continue
                t_det = _detection(uavs, world.discs[k], sensor, max(tau, world.appears[k]),
                                   t_next)
                if t_det is not None and (best is None or t_det < best[0]):
                    best = (t_det, "detect", k)
            if best is None:
                break
            tau, kind, k = best
            if kind == "due":
                act(tau)
            elif kind == "update":
                upd = updates[k]
                n_upd += 1
                old = world.discs[upd.threat]
                world.change(upd.threat, tau, ThreatDisc(
                    old.x_km, old.y_km, upd.radius_km or old.radius_km, upd.grade or old.grade))
                if world.known_since[upd.threat] is not None:
                    inform(tau, upd.threat, "update")
            else:
                inform(tau, k, "detect")
        for x in uavs:
            if not x.flying:
                continue
            leg = x.legs[-1]
            if leg.end_s <= t_next + 1e-9 and leg.t0_s <= t_next:
                x.arrival_s = leg.end_s
                p = leg.trajectory.at(leg.trajectory.length_km)
                x.track.append([leg.end_s, float(p[0]), float(p[1]), leg.speed_mps])
                events.append(Event(leg.end_s, "arrive", x.id, None, eta, None,
                                    f"{x.id} at its target"))
            else:
                p = x.position(t_next)
                x.track.append([t_next, float(p[0]), float(p[1]), x.leg_at(t_next).speed_mps])
        t = t_next
        if progress is not None:
            progress(t, eta)
        if t > limit:
            for x in uavs:
                if x.flying:
                    x.aborted = True
                    events.append(Event(t, "abort", x.id, None, eta, None,
                                        f"mission time limit {limit:.0f} s reached"))
    events.sort(key=lambda e: e.t_s)
    return _wrap(scenario, seed, plans, events, uavs, world, time.perf_counter() - t_start, dt)


def _still(point) -> Trajectory:
    from .smoothing import smooth_path

    return smooth_path([point], 1.0)


def _detection(uavs, disc: ThreatDisc, sensor: float, t0: float, t1: float) -> float | None:
    """The first time in ``[t0, t1]`` a flying UAV is within ``sensor`` of the disc's edge."""
    if t0 > t1:
        return None

    def gap(x, t):
        p = x.position(t)
        return math.hypot(p[0] - disc.x_km, p[1] - disc.y_km) - disc.radius_km - sensor

    first = None
    for x in uavs:
        if not x.flying:
            continue
        if gap(x, t0) <= 0:
            t_hit = t0
        elif gap(x, t1) <= 0:
            lo, hi = t0, t1
            for _ in range(50):
                mid = 0.5 * (lo + hi)
                if gap(x, mid) <= 0:
                    hi = mid
                else:
                    lo = mid
            t_hit = hi
        else:
            continue
        first = t_hit if first is None else min(first, t_hit)
    return first


def _wrap(scenario, seed, plans, events, uavs, world, elapsed, dt) -> Mission:
    out = []
    for x in uavs:
        tr = np.array(x.track)
        flown = 0.0
        if len(tr) > 1:
            # each piece of track counts the threats as they were at its end
            t_end = tr[1:, 0]
            for versions in world.versions:
                for v, (t_from, disc) in enumerate(versions):
                    t_to = versions[v + 1][0] if v + 1 < len(versions) else math.inf
                    on = (t_end >= t_from - 1e-12) & (t_end < t_to - 1e-12)
                    if on.any():
                        cost = segment_threat_cost(tr[:-1, 1:3][on], tr[1:, 1:3][on], [disc])
                        flown += float(cost.sum())
        radii = [r for leg in x.legs
                 for r in [leg.trajectory.min_radius_km] if r is not None]
        out.append({
            "id": x.id,
            "status": "arrived" if x.arrival_s is not None else "aborted",
            "track": tr.tolist(),
            "arrival_s": x.arrival_s,
            "threat_flown": flown,
            "min_turn_radius_km": min(radii) if radii else None,
        })
    arrivals = [x.arrival_s for x in uavs if x.arrival_s is not None]
    spread = max(arrivals) - min(arrivals) if arrivals else None
    threats = []
    for k, d in enumerate(world.discs):
        src = scenario.all_threats()[k]
        threats.append({
            "index": k, "center_km": [d.x_km, d.y_km], "radius_km": src.radius_km,
            "grade": src.grade, "popup": k >= world.n_known,
            "appears_at_s": world.appears[k] if k >= world.n_known else None,
            "detected_s": world.known_since[k] if k >= world.n_known else None,
            "history": world.history[k],
        })
    status = "ok" if all(x.arrival_s is not None for x in uavs) else "aborted"
    return Mission(scenario, seed, plans, events, out, threats, spread,
                   _min_separation(uavs), elapsed, status, {x.id: x for x in uavs})


def _min_separation(uavs) -> float | None:
    """Closest approach of any two UAVs at equal (grid) times while both fly."""
    tracks = [{round(p[0], 9): p[1:3] for p in x.track} for x in uavs]
    best = None
    for i in range(len(tracks)):
        for j in range(i + 1, len(tracks)):
            common = tracks[i].keys() & tracks[j].keys()
            if not common:
                continue
            a = np.array([tracks[i][t] for t in sorted(common)])
            b = np.array([tracks[j][t] for t in sorted(common)])
            d = float(np.hypot(*(a - b).T).min())
            best = d if best is None else min(best, d)
    return best
