"""Mission simulation (model §6): flight, sensing, pop-up threats and coordinated replanning.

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
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from . import separation
from ._warm import warm_up
from .flight import FlownPath, TurnLimit, envelope, flown_legs, verdict
from .mesh import Mesh
from .planners import Planner, make_planner
from .planning import Departure, plan_team
from .results import Event, Flight, Leg, Mission, Replan, TeamPlan, ThreatRecord
from .scenario import Scenario, Simulation
from .smoothing import smooth_path
from .statuses import EventKind, FlightStatus, MissionStatus, PlanStatus
from .threats import ThreatDisc, segment_threat_cost

__all__ = ["Event", "Mission", "ReplanPolicy", "simulate", "MIN_REPLAN_S"]

#: The shortest replanning deadline (s); the deadline is otherwise the time the first UAV
#: needs to reach its divert node.
MIN_REPLAN_S = 0.05


@dataclass(frozen=True)
class ReplanPolicy:
    """When news of threats makes the team replan (the paper's causes 1 and 2).

    News (a pop-up detected, a known threat's change shared) waits as *pending*. It is
    acted on at once when the last replan is at least ``interval_s`` ago, else when that
    interval is over, all the news of the interval together (hysteresis). Acting on it
    means replanning if some of it makes a UAV's remaining trajectory enter the threat;
    news that touches no remaining path is dropped. ``enabled=False`` never replans (the
    pre-plan is flown whatever is learned).
    """

    interval_s: float = 5.0
    enabled: bool = True

    @classmethod
    def of(cls, simulation: Simulation, enabled: bool = True) -> ReplanPolicy:
        """The policy of a scenario's ``simulation`` block."""
        return cls(simulation.replan_interval_s, enabled)

    def due_s(self, last_replan_s: float) -> float:
        """The earliest time pending news may be acted on."""
        return last_replan_s + self.interval_s

    def threats_hit(self, news: Mapping[int, str], remaining: Sequence[np.ndarray],
                    discs: Sequence[ThreatDisc]) -> list[int]:
        """The threats of ``news`` (in its order) that one of the ``remaining``
        trajectories (points along what each flying UAV has still to fly) enters."""
        return [k for k in news if any(_inside(r, discs[k]).any() for r in remaining)]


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


def _remaining(uav: _Flight, t: float, step_km: float = 0.1) -> np.ndarray:
    leg = uav.leg_at(t)
    s0 = float(leg.s_at(t))
    length = leg.trajectory.length_km
    n = max(int(math.ceil((length - s0) / step_km)), 1)
    return leg.trajectory.at(np.linspace(s0, length, n + 1))


@dataclass(frozen=True, eq=False)
class _Leg(Leg):
    """A leg as the mission flies it: also its plan's mesh nodes, the flight whose corners
    its trajectory rounds (``flight.kept`` index the plan's waypoints, which are the
    points before the first node, the nodes, then the exact target if it is not a node),
    and the heading into its first node, from which a divert node is found."""

    nodes: np.ndarray | None = None
    flight: FlownPath | None = None
    heading0: int = -1  # heading into nodes[0] (-1 unknown)


@dataclass
class _Flight:
    """One UAV's state while the mission runs."""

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


def _departure(uav: _Flight, t: float, mesh: Mesh) -> tuple[Departure, float]:
    """Where UAV's new plan begins if the team replans at ``t``: (departure, switch time).

    The UAV flies the corners of its flight, which skip the mesh nodes its shortcuts cut
    off. A node that is a corner is reached on the trajectory; one that is not is reached
    from the point of the flown polyline nearest to it, which the new plan passes first.
    Its heading there is the direction of the stretch it arrives on, rounded to the nearest
    mesh direction (the new plan keeps the leg it is flying as it is, so the rounding bends
    nothing the UAV flies).
    """
    leg = uav.leg_at(t)
    traj = leg.trajectory
    s = float(np.clip(leg.s_at(t), 0.0, traj.length_km))
    k = int(np.clip(np.searchsorted(traj.cum_km, s, side="right") - 1, 0, len(traj.pieces) - 1))
    if traj.pieces[k, 0] == 1:  # on an arc: fly it to its end, where a line begins
        s = float(traj.cum_km[k + 1])
    t_sw = leg.time_at(s)
    p_sw = traj.at(s)
    wp = leg.flight.corners_km
    along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(wp, axis=0).T))])
    (j,), (pos,), _ = _on_polyline(wp, along, p_sw[None])
    j = int(j)
    # each node of the plan: where along the corners the UAV comes to it, and from where
    node_pts = mesh.xy(leg.nodes)
    first = len(leg.flight.waypoints_km) - len(leg.nodes) - (
        0 if np.allclose(leg.flight.waypoints_km[-1], node_pts[-1]) else 1)
    corner_of = {int(w): c for c, w in enumerate(leg.flight.kept)}
    corners = [corner_of.get(first + i) for i in range(len(node_pts))]
    off = [i for i, c in enumerate(corners) if c is None]
    nearest = dict(zip(off, zip(*_on_polyline(wp, along, node_pts[off]), strict=True),
                       strict=True))
    reach = []  # (along, corner before it, point it is left from or None)
    for i, c in enumerate(corners):
        if c is not None:
            reach.append((along[c], c - 1, None))
        else:
            m, at, point = nearest[i]
            reach.append((at, int(m), point))
    # at least half a mesh step ahead, so that there is time to replan on the way
    ahead = [i for i in range(len(leg.nodes)) if reach[i][0] > pos + 0.5 * mesh.spacing_km]
    if not ahead:
        ahead = [len(leg.nodes) - 1]
    inside = mesh.in_threat(node_pts[ahead, 0], node_pts[ahead, 1])
    i = ahead[int(np.argmin(inside))] if not inside.all() else ahead[0]
    node = int(leg.nodes[i])
    at, m, point = reach[i]
    if i == 0 and point is None:
        heading = leg.heading0
    else:
        dx, dy = wp[m + 1] - wp[m]
        heading = int(np.rint(math.atan2(dy, dx) / (math.pi / 4.0))) % 8
    prefix = [tuple(p_sw)] + [tuple(q) for q in wp[j + 1 : m + 1]]
    if point is not None and np.hypot(*(point - node_pts[i])) > 1e-9:
        prefix.append(tuple(point))
        at += float(np.hypot(*(point - node_pts[i])))
    # when the UAV reaches the divert node on its old route: the replanning deadline
    reach_s = leg.time_at(s + at - pos)
    # what it flies until it leaves the old trajectory, which the others keep clear of
    before = separation.window(leg.motion, t, t_sw) if t_sw > t else None
    return Departure(node, heading, tuple(prefix), t_sw, before), reach_s


def _on_polyline(wp: np.ndarray, along: np.ndarray, q: np.ndarray):
    """The points of the polyline ``wp`` nearest to each of ``q`` (rows ``x, y``): the
    segments they lie on, their arc lengths (``along`` holds the corners') and the
    points."""
    seg = np.diff(wp, axis=0)
    seg_len = np.hypot(*seg.T)
    u = np.clip(np.sum((q[:, None] - wp[:-1]) * seg, axis=2) / np.maximum(seg_len**2, 1e-300),
                0.0, 1.0)
    foot = wp[:-1] + u[..., None] * seg
    m = np.argmin(np.hypot(*np.moveaxis(foot - q[:, None], -1, 0)), axis=1)
    rows = np.arange(len(q))
    return m, along[m] + u[rows, m] * seg_len[m], foot[rows, m]


class _MissionRun:
    """A mission while it is flown: the world, the UAVs' flights, the timeline, the plans
    and the pending news, advanced in steps of ``dt_s`` by :meth:`run`."""

    def __init__(self, scenario: Scenario, mesh: Mesh, seed: int, algorithm: str,
                 planner: Planner | None, policy: ReplanPolicy) -> None:
        self.scenario = scenario
        self.mesh = mesh
        self.seed = seed
        self.algorithm = algorithm
        self.planner = planner  # kept between plans (warm start), or None: a fresh one each
        self.policy = policy
        self.world = _World(scenario, mesh)
        self.by_id = {u.id: u for u in scenario.uavs}
        self.events: list[Event] = []
        self.plans: list[Replan] = []
        self.flights: list[_Flight] = []
        self.pending: dict[int, str] = {}  # threat -> cause ("popup" or "update")
        self.last_replan_s = -math.inf
        self.eta_s: float | None = None
        self.updates = sorted(scenario.threat_updates, key=lambda u: u.at_s)
        self.n_updates = 0  # updates applied so far

    # -- planning ---------------------------------------------------------------------------
    def _plan(self, **kwargs) -> TeamPlan:
        return plan_team(self.scenario, self.mesh, algorithm=self.algorithm,
                         planner=self.planner, **kwargs)

    def preplan(self) -> None:
        """Plan from the starts at time 0 and put every UAV on its first leg."""
        pre = self._plan(seed=self.seed)
        self.plans.append(Replan(0.0, "preplan", pre))
        for u in pre.uavs:
            if u.trajectory is None or not u.speed_mps:
                start = self.by_id[u.id].start_km
                state = _Flight(u.id, [_Leg(0.0, smooth_path([start], 1.0), 1.0,
                                            nodes=np.array([self.mesh.node_at(*start)]))])
                state.aborted = True
                self.events.append(Event(0.0, EventKind.ABORT, u.id, None, None, None,
                                         f"no plan at the start: {u.status}"))
            else:
                state = _Flight(u.id, [_Leg(u.departure_s, u.trajectory, u.speed_mps,
                                            u.timetable, u.chosen.nodes, u.chosen.flight,
                                            u.start_heading)])
            self.flights.append(state)
        self.eta_s = pre.eta_s
        for state in self.flights:
            state.track.append([0.0, *map(float, state.position(0.0)),
                                state.legs[0].speed_at(0.0)])

    def replan(self, t: float, cause: str, hit: list[int]) -> None:
        """The whole team replans at ``t`` from its divert nodes (``hit``: the threats)."""
        flying = [x for x in self.flights if x.flying]
        if not flying:
            return
        deps = [_departure(x, t, self.mesh) for x in flying]
        # the plan must be ready before the first UAV reaches its divert node
        budget = max(min(r for _, r in deps) - t, MIN_REPLAN_S)
        if self.scenario.planner.time_limit_s is not None:
            budget = min(budget, self.scenario.planner.time_limit_s)
        tic = time.perf_counter()
        plan = self._plan(seed=self.seed + len(self.plans),
                          uavs=[self.by_id[x.id] for x in flying],
                          departures=[d for d, _ in deps], time_limit_s=budget)
        compute = time.perf_counter() - tic
        self.plans.append(Replan(t, cause, plan))
        for x, (dep, _), up in zip(flying, deps, plan.uavs, strict=True):
            if up.trajectory is None or up.speed_mps is None:
                self.events.append(Event(t, EventKind.REPLAN, x.id, hit[0], None, None,
                                         f"replanning failed ({up.status}); keeps its old plan"))
                continue
            x.legs = [leg for leg in x.legs if leg.t0_s <= t + 1e-12]
            x.legs.append(_Leg(dep.offset_s, up.trajectory, up.speed_mps, up.timetable,
                               up.chosen.nodes, up.chosen.flight, dep.heading))
        detail = (f"{cause} of threat{'s' if len(hit) > 1 else ''} "
                  f"{', '.join(map(str, hit))}: team replans, status {plan.status}")
        inside = [x.id for x in flying if self.mesh.in_threat(*x.position(t))]
        if inside:
            detail += f"; {', '.join(inside)} inside a threat, diverted to the first safe node"
        target_hit = [x.id for x in flying if self.mesh.in_threat(*self.by_id[x.id].target_km)]
        if target_hit:
            detail += f"; target of {', '.join(target_hit)} inside a threat"
        if plan.status == PlanStatus.NO_SIMULTANEOUS_ARRIVAL:
            detail += "; simultaneous arrival impossible, each UAV arrives as close as it can"
        if plan.eta_s is not None:
            self.eta_s = plan.eta_s
        self.events.append(Event(t, EventKind.REPLAN, None, hit[0], plan.eta_s, compute,
                                 detail))

    # -- news -------------------------------------------------------------------------------
    def inform(self, t: float, k: int, kind: EventKind) -> None:
        """Share threat ``k``'s news with the team; act on it if the policy allows now."""
        self.world.learn(k, t)
        d = self.world.discs[k]
        self.events.append(Event(t, kind, None, k, None, None,
                                 f"threat {k} at ({d.x_km:g}, {d.y_km:g}) radius "
                                 f"{d.radius_km:g} km grade {d.grade:g}"))
        self.pending[k] = "popup" if kind == EventKind.DETECT else "update"
        if t >= self.policy.due_s(self.last_replan_s):
            self.act(t)

    def act(self, t: float) -> None:
        """Replan now if the pending news makes any remaining path enter a threat."""
        news = dict(self.pending)
        self.pending.clear()
        remaining = [_remaining(x, t) for x in self.flights if x.flying]
        hit = self.policy.threats_hit(news, remaining, self.world.discs)
        if hit and self.policy.enabled:
            self.last_replan_s = t
            self.replan(t, news[hit[0]], hit)

    def _next_news(self, tau: float, t_next: float) -> tuple[float, str, int] | None:
        """The earliest happening in ``(tau, t_next]``: a threat update, pending news
        falling due, or a detection (exact, by bisection)."""
        best: tuple[float, str, int] | None = None
        if self.n_updates < len(self.updates) and self.updates[self.n_updates].at_s <= t_next:
            best = (max(self.updates[self.n_updates].at_s, tau), "update", self.n_updates)
        due = self.policy.due_s(self.last_replan_s)
        if self.pending and due <= t_next:
            t_due = max(due, tau)
            if best is None or t_due < best[0]:
                best = (t_due, "due", -1)
        world = self.world
        for k in range(world.n_known, len(world.discs)):
            if world.known_since[k] is not None:
                continue
            t_det = _detection(self.flights, world.discs[k],
                               self.scenario.simulation.sensor_range_km,
                               max(tau, world.appears[k]), t_next)
            if t_det is not None and (best is None or t_det < best[0]):
                best = (t_det, "detect", k)
        return best

    def _apply_update(self, tau: float, k: int) -> None:
        upd = self.updates[k]
        self.n_updates += 1
        old = self.world.discs[upd.threat]
        self.world.change(upd.threat, tau, ThreatDisc(
            old.x_km, old.y_km, upd.radius_km or old.radius_km, upd.grade or old.grade))
        if self.world.known_since[upd.threat] is not None:
            self.inform(tau, upd.threat, EventKind.UPDATE)

    # -- flight -----------------------------------------------------------------------------
    def _fly_to(self, t_next: float) -> None:
        """Record every flying UAV's position at ``t_next``, or its arrival before it."""
        for x in self.flights:
            if not x.flying:
                continue
            leg = x.legs[-1]
            if leg.end_s <= t_next + 1e-9 and leg.t0_s <= t_next:
                x.arrival_s = leg.end_s
                p = leg.trajectory.at(leg.trajectory.length_km)
                x.track.append([leg.end_s, float(p[0]), float(p[1]), leg.speed_at(leg.end_s)])
                self.events.append(Event(leg.end_s, EventKind.ARRIVE, x.id, None, self.eta_s,
                                         None, f"{x.id} at its target"))
            else:
                p = x.position(t_next)
                x.track.append([t_next, float(p[0]), float(p[1]),
                                x.leg_at(t_next).speed_at(t_next)])

    def run(self, progress: Callable[[float, float | None], None] | None = None) -> None:
        """Fly until every UAV has arrived or been aborted."""
        self.preplan()
        sim = self.scenario.simulation
        limit = sim.max_time_s or 3.0 * (self.eta_s or 0.0) + 600.0
        t = 0.0
        while any(x.flying for x in self.flights):
            t_next = t + sim.dt_s
            tau = t
            while (news := self._next_news(tau, t_next)) is not None:
                tau, kind, k = news
                if kind == "due":
                    self.act(tau)
                elif kind == "update":
                    self._apply_update(tau, k)
                else:
                    self.inform(tau, k, EventKind.DETECT)
            self._fly_to(t_next)
            t = t_next
            if progress is not None:
                progress(t, self.eta_s)
            if t > limit:
                for x in self.flights:
                    if x.flying:
                        x.aborted = True
                        self.events.append(Event(t, EventKind.ABORT, x.id, None, self.eta_s,
                                                 None, f"mission time limit {limit:.0f} s "
                                                       "reached"))
        self.events.sort(key=lambda e: e.t_s)

    # -- the result -------------------------------------------------------------------------
    def _threat_flown(self, track: np.ndarray) -> float:
        """Eq. 2 along a track, each piece counting the threats as they were at its end."""
        flown = 0.0
        if len(track) > 1:
            t_end = track[1:, 0]
            for versions in self.world.versions:
                for v, (t_from, disc) in enumerate(versions):
                    t_to = versions[v + 1][0] if v + 1 < len(versions) else math.inf
                    on = (t_end >= t_from - 1e-12) & (t_end < t_to - 1e-12)
                    if on.any():
                        cost = segment_threat_cost(track[:-1, 1:3][on], track[1:, 1:3][on],
                                                   [disc])
                        flown += float(cost.sum())
        return flown

    def result(self, elapsed_s: float) -> Mission:
        flights = []
        for x in self.flights:
            track = np.array(x.track)
            radii = [r for leg in x.legs for r in [leg.trajectory.min_radius_km]
                     if r is not None]
            flown, speeds = flown_legs(x.legs, float(track[-1, 0]))
            flights.append(Flight(
                id=x.id,
                status=FlightStatus.ARRIVED if x.arrival_s is not None else FlightStatus.ABORTED,
                track=track,
                arrival_s=x.arrival_s,
                threat_flown=self._threat_flown(track),
                min_turn_radius_km=min(radii) if radii else None,
                legs=tuple(x.legs),
                envelope=envelope(flown, speeds),
                verdict=verdict(flown, speeds, TurnLimit.of(self.by_id[x.id])),
            ))
        arrivals = [x.arrival_s for x in self.flights if x.arrival_s is not None]
        world = self.world
        threats = []
        for k, d in enumerate(world.discs):
            src = self.scenario.all_threats()[k]
            popup = k >= world.n_known
            threats.append(ThreatRecord(
                index=k, center_km=(d.x_km, d.y_km), radius_km=src.radius_km,
                grade=src.grade, popup=popup,
                appears_at_s=world.appears[k] if popup else None,
                detected_s=world.known_since[k] if popup else None,
                history=tuple(world.history[k]),
            ))
        return Mission(
            scenario=self.scenario,
            seed=self.seed,
            plans=tuple(self.plans),
            events=tuple(self.events),
            uavs=tuple(flights),
            threats=tuple(threats),
            arrival_spread_s=max(arrivals) - min(arrivals) if arrivals else None,
            min_separation_km=_min_separation(self.flights,
                                              self.scenario.planner.separation_km),
            simulate_s=elapsed_s,
            status=MissionStatus.OK if len(arrivals) == len(self.flights)
            else MissionStatus.ABORTED,
        )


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
        Keep the planner between plans, and so the colonies' pheromone, per UAV (OMPL's
        ``clear_query``); ``False`` plans each time with a fresh planner.
    replan
        ``False`` flies the pre-plan whatever is detected (a baseline for comparisons).
    progress
        Called as ``progress(t_s, eta_s)`` after every step, for progress bars.
    mesh
        The scenario's prepared mesh (``Mesh.from_scenario(scenario)``: known threats,
        edge costs), to save building it; the mission adds what it learns to a copy, so
        ``mesh`` is left as it is. Built from the scenario when omitted.
    """
    seed = scenario.planner.seed if seed is None else seed
    algorithm = algorithm or scenario.planner.algorithm
    # before the clock: no plan's compute time counts a compilation
    warm_up(scenario, algorithm)
    t_start = time.perf_counter()
    mesh = Mesh.from_scenario(scenario) if mesh is None else mesh.copy()
    planner = make_planner(algorithm, scenario.planner) if warm_start else None
    run = _MissionRun(scenario, mesh, seed, algorithm, planner,
                      ReplanPolicy.of(scenario.simulation, enabled=replan))
    run.run(progress)
    return run.result(time.perf_counter() - t_start)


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


def _flown_motion(flight: _Flight) -> np.ndarray:
    """Where a UAV was when, over the whole mission (:mod:`uavplan.separation`): each leg
    until the next one began."""
    legs = []
    for leg in flight.legs:
        table = leg.timetable
        legs.append(separation.Leg(leg.trajectory, leg.t0_s, leg.speed_mps) if table is None
                    else separation.Leg(leg.trajectory, leg.t0_s, table.speeds_mps,
                                        table.s_km[:-1]))
    return separation.mission_motion(legs)


def _min_separation(flights: list[_Flight], separation_km: float) -> float | None:
    """The closest approach of any two UAVs at the same instant over the mission, exempt
    times excluded (:func:`uavplan.separation.min_separation_km`)."""
    return separation.min_separation_km([_flown_motion(x) for x in flights], separation_km)
