"""Conflict repair, for either deconfliction rule (model §4.2, §4.3).

*Space-time* (:func:`separate_in_space_time`): the decider's choice is timed UAV after
UAV, rerouted in time where timing alone cannot separate it, and tried at later ETAs, until
every pair keeps the separation at every instant.

*Nodes* (:func:`repair_conflicts`): when the decider's choice still shares mesh nodes
between UAVs, the repair offers it candidates that do not. It takes the UAVs' candidates
and adds more (:meth:`CandidateSets.offer`); the decider, which it asks again after each
round, chooses among all of them. In order:

1. a UAV whose planner found no path gets its exact optimum as a stand-in;
2. up to three rounds of rerouting: in priority order (longest trip first), each UAV
   that shares nodes with a higher-priority one is rerouted exactly around the paths
   chosen so far, and each round's choice is handed to the decider as a whole
   assignment to start from;
3. if nodes were shared at first, the prioritized plan is one more candidate per UAV,
   and where nodes are still shared, so are the prioritized plans that put each of the
   (at most :data:`EXTRA_ORDERS`) UAVs sharing most first, and last (teams of at most
   :data:`EXTRA_ORDERS_UAVS`).

The stop condition is asked between rounds and before each extra order.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from . import _search as S
from . import _spacetime as ST
from . import exact, retiming
from . import separation as sep_mod
from .candidates import CandidateSets
from .coordination import Decision
from .mesh import allowed_turn
from .planners import Query
from .smoothing import Trajectory
from .stop import Flag, Stop

__all__ = ["repair_conflicts", "stand_ins", "separate_in_space_time", "Flown", "Separated",
           "EXTRA_ORDERS", "EXTRA_ORDERS_UAVS", "REROUTE_ROUNDS"]

#: While nodes are still shared, the repair also offers the prioritized plans that put
#: each of the ``EXTRA_ORDERS`` UAVs sharing most first, and last, for teams of at most
#: ``EXTRA_ORDERS_UAVS`` UAVs (each plan is one exact search per UAV).
EXTRA_ORDERS = 4
EXTRA_ORDERS_UAVS = 12
#: Rounds of prioritized rerouting at most.
REROUTE_ROUNDS = 3

#: The decider on the current candidates, starting from the given whole assignments.
Decide = Callable[[list[list[int | None]]], Decision]


class _Occupancy:
    """The nodes of some paths, to ask whether another path shares one with them (a
    common first node or a common last node excepted, as in
    :func:`uavplan.coordination.team_conflicts`)."""

    def __init__(self, n_nodes: int) -> None:
        self.through = np.zeros(n_nodes, dtype=np.int64)
        self.first = np.zeros(n_nodes, dtype=np.int64)
        self.last = np.zeros(n_nodes, dtype=np.int64)

    def add(self, nodes: np.ndarray) -> None:
        self.through[np.unique(nodes)] += 1
        self.first[nodes[0]] += 1
        self.last[nodes[-1]] += 1

    def meets(self, nodes: np.ndarray) -> bool:
        u = np.unique(nodes)
        shared = self.through[u] - (u == nodes[0]) * self.first[u] \
            - (u == nodes[-1]) * self.last[u]
        return bool((shared > 0).any())


def stand_ins(query: Query, cands: CandidateSets, ids) -> list[str]:
    """UAVs without a candidate (every ant of the colony died) get their exact path."""
    notes = []
    for i, found in enumerate(cands.sets):
        if found:
            continue
        path = exact.optimal_path(query.mesh, query.starts[i], query.headings[i],
                                  query.targets[i], query.turn)
        if len(path):
            cands.offer(i, path)
            notes.append(f"{ids[i]}: no ant reached the target; the exact path is used")
    return notes


def _reroute(query: Query, i: int, choice, cands: CandidateSets) -> np.ndarray:
    """UAV ``i``'s best path avoiding the nodes the other UAVs have chosen."""
    blocked = np.zeros(query.mesh.n_nodes, dtype=np.bool_)
    for j, a in enumerate(choice):
        if j != i and a is not None:
            blocked[cands[j][a].nodes] = True
    blocked[[query.starts[i], query.targets[i]]] = False
    return exact.optimal_path(query.mesh, query.starts[i], query.headings[i], query.targets[i],
                              query.turn, blocked)


def _reroute_round(query: Query, cands: CandidateSets, decision: Decision, order):
    """One round of prioritized rerouting from the decider's choice: the new whole
    assignment, and whether it holds a new candidate."""
    choice = list(decision.choice)
    added = False
    above = _Occupancy(query.mesh.n_nodes)
    for i in order:
        if choice[i] is None:
            continue
        if above.meets(cands[i][choice[i]].nodes):
            path = _reroute(query, i, choice, cands)
            if len(path):
                k, new = cands.offer(i, path)
                choice[i] = k
                added |= new
        above.add(cands[i][choice[i]].nodes)
    return choice, added


def _extra_orders(decision: Decision, order, n: int) -> list[list[int]]:
    """Priority orders that put each UAV sharing most nodes first, and last."""
    shared = np.zeros(n)
    for i, j, k in decision.conflicts:
        shared[[i, j]] += k
    orders = []
    for f in np.argsort(-shared, kind="stable")[:min(EXTRA_ORDERS, (shared > 0).sum())]:
        rest = [k for k in order if k != f]
        orders += [[int(f), *rest], [*rest, int(f)]]
    return orders


def repair_conflicts(query: Query, cands: CandidateSets, decide: Decide, stop: Stop,
                     ids) -> tuple[Decision, list[str]]:
    """The decider's choice after repairing (see the module's steps), and notes for the
    user (UAV ``i`` is named ``ids[i]``)."""
    notes = stand_ins(query, cands, ids)
    seeds: list[list[int | None]] = []
    decision = decide(seeds)
    n = len(cands)
    order = exact.priority_order(query.mesh, query.starts, query.targets)
    conflicted = bool(decision.conflicts)
    for _ in range(min(n, REROUTE_ROUNDS)):
        if not decision.conflicts or decision.eta_s is None or stop():
            break
        choice, added = _reroute_round(query, cands, decision, order)
        if not added:
            break
        seeds.append(choice)
        decision = decide(seeds)
    if not conflicted or stop():
        return decision, notes

    def offer_prioritized(paths) -> None:
        seeds.append([cands.offer(i, q)[0] if len(q) else None for i, q in enumerate(paths)])

    args = (query.mesh, query.starts, query.headings, query.targets, query.turn)
    offer_prioritized(exact.prioritized(*args, order))
    decision = decide(seeds)
    if decision.conflicts and n <= EXTRA_ORDERS_UAVS:
        for paths in exact.prioritized_orders(*args, _extra_orders(decision, order, n), stop):
            if paths is not None:
                offer_prioritized(paths)
        decision = decide(seeds)
    return decision, notes


# -- space-time separation ----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Flown:
    """What the space-time repair needs of a UAV under a decision: its flown trajectory
    (holding loops included; ``None`` if it does not fly), when it departs and arrives,
    its speed range, its timing and the flight it is timed by (see :mod:`uavplan.flight`)."""

    trajectory: Trajectory | None
    departure_s: float
    arrival_s: float | None
    speed_range_mps: tuple[float, float]
    timing: object = None
    flight: object = None


@dataclass(frozen=True, eq=False)
class Separated:
    """The space-time repair's answer: the decision, each UAV's timetable (``None`` if it
    does not fly), the team's conflicts flying them, and the candidates the decision's
    choice indexes."""

    decision: Decision
    tables: list
    separation: sep_mod.Separation
    cands: CandidateSets


#: Later ETAs tried, as shares of the flight time to the earliest ETA: a later ETA gives
#: the UAVs speed slack to pass the same places at different moments.
ETA_STEPS = (0.0, 0.05, 0.1, 0.2)
#: Passes with reroutes per ETA, each timing first the UAVs that the passes before could
#: not place.
REROUTE_PASSES = 3
#: Expansions a timed reroute may spend, per (node, heading) state of the mesh.
REROUTE_BUDGET = 4
#: The timed search's weight on its heuristic (weighted A*: a path at most this much
#: dearer than the cheapest clear one, found with far fewer expansions).
REROUTE_WEIGHT = 1.1
#: Timed searches per reroute at most (each at the speed the last one's path takes).
REROUTE_SPEED_TRIES = 3
#: A repair whose earliest choice flies paths of this many mesh nodes in all (a large
#: team: seconds a pass) tries the later ETAs on uavplan's threads while it tries the
#: earlier ones, each thread taking the next ETA when it is free; a later one stops as
#: soon as an earlier one is separated. The ETAs do not depend on each other, so the plan
#: is the same on any number of threads.
SPECULATE_NODES = 30_000
#: What a timed reroute keeps beyond the separation away from its ends (km, at least the
#: mesh spacing): flown a little faster or slower than the search assumed, it stays clear.
REROUTE_BERTH_KM = 1.0


def _timed_heuristic(mesh, bounds) -> Callable[[int], np.ndarray]:
    """The timed search's heuristic towards a target: a lower bound of each node's cost to
    it (the planner's ``bounds``, else a node-only reverse Dijkstra) times
    :data:`REROUTE_WEIGHT`, in float64 as the kernel takes it; made on first use, once per
    target (the searches share one table of incoming costs, made on the first)."""
    made: dict[int, np.ndarray] = {}

    @functools.cache
    def incoming() -> tuple[np.ndarray, float]:
        return S.incoming_cost(mesh.neighbor, mesh.cost)

    def heuristic(target: int) -> np.ndarray:
        if target not in made:
            h = bounds.get(target)
            if h is None:
                blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
                h = S.node_cost_to_go_in(mesh.neighbor, *incoming(), target, blocked)
            made[target] = np.ascontiguousarray(h, dtype=np.float64) * REROUTE_WEIGHT
        return made[target]

    return heuristic


def _timed_reroute(query: Query, k: int, flown: Flown, scheduler, separation_km: float,
                   heuristic: Callable[[int], np.ndarray], hold_km: float = 0.0) -> np.ndarray:
    """UAV ``k``'s cheapest path that keeps clear of where the UAVs timed so far are when it
    passes, flying at the speed that path takes to arrive on time (the search assumes a
    speed, and is run again at the speed its path takes while their lengths differ by
    more than 1%); empty when there is none. A UAV that flies ``hold_km`` of holding loops
    first sets out when they end, at its speed (its loops absorb a new path's length).
    ``heuristic`` is :func:`_timed_heuristic`'s."""
    mesh = query.mesh
    target = int(query.targets[k])
    h = heuristic(target)
    flight_s = flown.arrival_s - flown.departure_s
    length = flown.trajectory.length_km
    departure_s, tries = flown.departure_s, REROUTE_SPEED_TRIES
    if hold_km:
        hold_s = hold_km * 1000.0 / flown.timing.speed_mps
        departure_s, flight_s, length = departure_s + hold_s, flight_s - hold_s, length - hold_km
        tries = 1
    skip = scheduler._skip(k, np.array([mesh.xy(int(query.starts[k])), mesh.xy(target)]))
    own = np.zeros(skip.shape[1], dtype=np.bool_)
    own[k] = True  # its holding loops, in the grid before it is timed
    found = np.empty(0, dtype=np.int64)
    for _ in range(tries):
        path = ST.timed_astar(mesh.neighbor, mesh.cost, mesh.step_km, mesh.nx,
                              mesh.spacing_km, h, int(query.starts[k]),
                              int(query.headings[k]), target, query.turn, departure_s,
                              flight_s / max(length, 1e-9), *scheduler.grid,
                              separation_km + max(REROUTE_BERTH_KM, mesh.spacing_km),
                              retiming.SAMPLE_S / 2.0, skip[0], skip[1], own, separation_km,
                              REROUTE_BUDGET * mesh.n_nodes * 8,
                              separation_km + retiming.TIGHT_KM, 3.0 * separation_km,
                              ST.search_work(mesh.n_nodes))
        path = _without_loops(mesh, path, int(query.headings[k]), query.turn)
        if len(path) == 0:
            break  # the last path found stands
        found = path
        now = float(mesh.step_km[mesh.directions(path)].sum())
        if abs(now - length) <= 0.01 * length:
            break
        length = now
    return found


def _without_loops(mesh, path: np.ndarray, heading: int, turn: int) -> np.ndarray:
    """``path`` with each loop cut out (a timed search may circle to let another UAV pass;
    a path visits each node once, and the timetable waits by flying slower instead), or
    empty when a cut would break the turning rule."""
    path = [int(u) for u in path]
    while len(set(path)) < len(path):
        seen: dict[int, int] = {}
        for j, u in enumerate(path):
            if u in seen:
                i = seen[u]
                break
            seen[u] = j
        path = path[: i + 1] + path[j + 1:]
        if i < len(path) - 1:
            into = heading if i == 0 else mesh.direction(path[i - 1], path[i])
            if not allowed_turn(into, mesh.direction(path[i], path[i + 1]), turn):
                return np.empty(0, dtype=np.int64)
    return np.array(path, dtype=np.int64)


SpaceTimeDecide = Callable[["float | None", CandidateSets], Decision]

#: A holding UAV that could not be timed, or is in conflict, is given this share of its
#: speed range above its least speed (and loops to match) in the next pass: at the least
#: speed it could neither fly its path slower nor its loops faster, and so could not give
#: way in time at all. (More speed, the same time: more distance flown, so only those.)
HOLD_SLACK = 0.2


def _retimed(decision: Decision, choice, timings) -> Decision:
    """The decision with these choices and timings, its speeds and holds read from them."""
    return replace(decision, choice=choice, timing=timings,
                   speed_mps=[t.speed_mps if t else None for t in timings],
                   hold=[(t.hold_loops, t.hold_radius_km) if t and t.hold_loops else None
                         for t in timings])


def _hold_slack(decision: Decision, flown: list[Flown], which) -> Decision:
    """The decision with the speed of each holding UAV of ``which`` raised to
    :data:`HOLD_SLACK` of its range (the same ETA; more, or wider, loops)."""
    timings = list(decision.timing)
    for k in which:
        f = flown[k]
        t = timings[k]
        if t is None or not t.hold_loops or f.arrival_s is None:
            continue
        vmin, vmax = f.speed_range_mps
        want = vmin + HOLD_SLACK * (vmax - vmin)
        if t.speed_mps < want:
            timings[k] = f.flight.hold_at(want, f.arrival_s - f.departure_s) or t
    return _retimed(decision, decision.choice, timings)


def _time_team(query, cands, decision, fly, separation_km, before, stop, reroute,
               heuristic, first=(), profiles=True):
    """One pass of prioritized planning in time (:mod:`uavplan.retiming`); with
    ``reroute``, a UAV that cannot be timed on its path is rerouted around the UAVs timed
    before it (a timed A*) and timed on the new path (a holding UAV keeps its speed and
    flies the loops that fill its time on the new path). ``fly(decision)`` gives the
    flights of a decision. Returns the decision (with the reroutes chosen), the flights,
    the timetables, their motions and the UAVs left untimed. The UAVs ``first`` are timed
    first, the others by least slack. Without ``profiles`` every UAV keeps its constant
    speed (a timetable only checks it). ``before[k]`` is what UAV ``k`` flies before its
    departure (replanning: the rest of its old leg), which the others keep clear of."""
    flown = fly(decision)
    n = len(flown)
    trajs = [f.trajectory for f in flown]
    deps = [f.departure_s for f in flown]
    arrs = [f.arrival_s if f.arrival_s is not None else f.departure_s for f in flown]
    ranges = [f.speed_range_mps for f in flown]
    flying = [k for k in range(n) if trajs[k] is not None]
    tables = [None] * n
    if not flying:
        return decision, flown, tables, [None] * n, []
    mesh = query.mesh
    extent = (0.0, 0.0, (mesh.nx - 1) * mesh.spacing_km, (mesh.ny - 1) * mesh.spacing_km)
    for k in flying:
        pts = trajs[k].sample(retiming.KNOT_KM)
        extent = (*np.minimum(extent[:2], pts.min(axis=0)),
                  *np.maximum(extent[2:], pts.max(axis=0)))
    ends = [(query.mesh.xy(int(query.starts[k])), query.mesh.xy(int(query.targets[k])))
            for k in range(n)]
    capacity = 2 * retiming.sample_capacity(trajs, deps, arrs)  # reroutes may be longer
    capacity += sum(len(sep_mod.track(m, retiming.SAMPLE_S)) for m in before if m is not None)
    choice, timings = list(decision.choice), list(decision.timing)
    hold_km = [2.0 * np.pi * t.hold_radius_km * t.hold_loops if t else 0.0 for t in timings]
    span = (min(deps[k] for k in flying), max(arrs[k] for k in flying))
    scheduler = retiming.Scheduler(extent, capacity, n, ends, separation_km,
                                   max(r[1] for r in ranges), span_s=span)
    for k, m in enumerate(before):
        if m is not None:
            scheduler.add(k, m)
    for k in flying:  # holding loops first, flown at their speed: the others keep clear
        if hold_km[k]:
            loops = retiming.Timetable.constant(trajs[k].length_km, deps[k], arrs[k])
            scheduler.add(k, loops.motion(trajs[k]), to_s=loops.time_at(hold_km[k]))
    flown = list(flown)
    loops_changed = [False] * n

    def prepared(k: int, motion) -> tuple:
        return k, sep_mod.Prepared(motion, separation_km), _box(motion, separation_km)

    timed = [prepared(k, m) for k, m in enumerate(before) if m is not None]

    def clear(k: int, motion) -> bool:
        """Whether ``motion`` keeps the separation from every UAV timed so far (exactly)."""
        box = _box(motion, 0.0)
        mine = None
        for j, other, b in timed:
            if j == k or np.any(box[:2] > b[2:]) or np.any(b[:2] > box[2:]):
                continue
            mine = mine or sep_mod.Prepared(motion, separation_km)
            d = sep_mod.approach_km(mine, other)
            if d is not None and d < separation_km - sep_mod.TOL_KM:
                return False
        return True

    def timetable(k: int, trajectory, timing, flight):
        """With room to spare first, else keeping the separation alone (the grid is then
        no proof: the exact check decides, as it does for holding loops, which the grid
        checks only where they end; the others keep clear of the loops themselves, in
        the grid, flown at the UAV's speed, before any UAV is timed). Returns the
        timetable and, when the exact check computed it, its motion (else ``None``)."""
        speeds = ranges[k] if profiles else (timing.speed_mps,) * 2
        cap = timing.speed_mps if flight.limit.speed_dependent else None
        for tight in (False, True):
            table = scheduler.timetable(k, trajectory, deps[k], arrs[k], speeds, hold_km[k],
                                        cap, tight, timing.speed_mps)
            if table is None:
                continue
            if not (tight or hold_km[k]):
                return table, None
            motion = table.motion(trajectory)
            if clear(k, motion):
                return table, motion
        return None, None

    failed, motions = [], [None] * n
    order = retiming.slack_order(trajs, deps, arrs, ranges)
    order = [k for k in first if k in order] + [k for k in order if k not in first]
    for k in order:
        f = flown[k]
        table, motion = (None, None) if stop() else timetable(k, f.trajectory, f.timing,
                                                              f.flight)
        if table is None and reroute and not stop():
            path = _timed_reroute(query, k, f, scheduler, separation_km, heuristic,
                                  hold_km[k])
            # shortcut first (fewer turns, ones a bank-limited UAV can fly), else as found
            ways = (True, False) if cands.shortcuts else (False,)
            for shortcut in ways if len(path) else ():
                a, _ = cands.offer(k, path, shortcuts=shortcut)
                flight = cands[k][a].flight
                lo, hi = flight.window_s()
                flight_s = arrs[k] - deps[k]
                timing = None
                if a != choice[k] and hold_km[k]:
                    timing = flight.hold_at(f.timing.speed_mps, flight_s)
                elif a != choice[k] and lo <= flight_s <= hi:
                    timing = flight.speed_for(flight_s)
                if timing is None:
                    continue
                tried = replace(decision, choice=[*choice[:k], a, *choice[k + 1:]],
                                timing=[*timings[:k], timing, *timings[k + 1:]])
                new = fly(tried)[k]
                was = hold_km[k]
                hold_km[k] = (2.0 * np.pi * timing.hold_radius_km * timing.hold_loops
                              if timing.hold_loops else 0.0)
                table, motion = timetable(k, new.trajectory, timing, flight)
                if table is not None:
                    choice[k], timings[k], flown[k] = a, timing, new
                    loops_changed[k] = bool(was)
                    break
                hold_km[k] = was
        if table is None:
            failed.append(k)
            table = retiming.Timetable.constant(flown[k].trajectory.length_km, deps[k],
                                                arrs[k])
        tables[k] = table
        # the holding loops are in the grid already, unless a reroute changed them
        hold_s = table.time_at(hold_km[k]) if hold_km[k] and not loops_changed[k] else -np.inf
        if motion is None:
            motion = table.motion(flown[k].trajectory)
        motions[k] = motion
        scheduler.add(k, motion, from_s=hold_s)
        timed.append(prepared(k, motion))
    return _retimed(decision, choice, timings), flown, tables, motions, failed


def _box(motion: np.ndarray, margin_km: float) -> np.ndarray:
    """``(xmin, ymin, xmax, ymax)`` of where a motion goes, widened by ``margin_km``."""
    xy = sep_mod.track(motion, 1.0)[:, 1:3]
    return np.concatenate([xy.min(axis=0) - margin_km, xy.max(axis=0) + margin_km])


def _at_eta(query: Query, cands: CandidateSets, decision: Decision, fly, separation_km: float,
            stop: Stop, ids, before: list, profiles: bool, heuristic) -> tuple:
    """The passes of :func:`separate_in_space_time` at one ETA, from the decider's
    ``decision``, rerouting into ``cands`` (this ETA's own): ``((pairs, cost), Separated)``
    of the first conflict-free pass, else of the one with the fewest conflicting pairs (then
    the cheapest)."""
    index = {uid: k for k, uid in enumerate(ids)}
    best = None
    first: list[int] = []  # the UAVs a reroute pass could not place: timed first next
    slack: set[int] = set()  # the UAVs that fly their loops faster (if they hold)
    passes = (False, *(True,) * REROUTE_PASSES)
    if not any(decision.hold):
        # with no UAV holding, the first reroute pass would time the UAVs before the
        # first one timing alone cannot place just as timing alone did
        passes = passes[1:]
    for reroute in passes:
        # each pass keeps the reroutes of the passes before
        if slack:
            decision = _hold_slack(decision, fly(decision), sorted(slack))
        decision, flown, tables, motions, failed = _time_team(
            query, cands, decision, fly, separation_km, before, stop, reroute,
            heuristic, first, profiles)
        motions = [sep_mod.after(b, m) if m is not None else None
                   for m, b in zip(motions, before, strict=True)]
        checked = sep_mod.check_team(motions, separation_km, ids)
        pairs = len({v.uavs for v in checked.violations})
        cost = sum(cands[i][a].planning_cost for i, a in enumerate(decision.choice)
                   if a is not None)
        if best is None or (pairs, cost) < best[0]:
            best = ((pairs, cost), Separated(decision, tables, checked, cands))
        if not pairs or stop():
            break
        near = [index[u] for v in checked.violations for u in v.uavs]
        again = list(dict.fromkeys(failed + near + first))
        if again == first and set(again) <= slack:
            break  # another pass would time them the same way
        if reroute:  # after timing alone the next pass reroutes them where they failed
            first = again
        slack |= set(again)
    return best


def separate_in_space_time(query: Query, cands: CandidateSets, decide: SpaceTimeDecide,
                           fly: Callable[[Decision, CandidateSets], list[Flown]],
                           separation_km: float, stop: Stop, ids,
                           before: Sequence[np.ndarray | None] | None = None,
                           profiles: bool = True, bounds=None) -> Separated:
    """Keep every pair of UAVs ``separation_km`` apart at every instant.

    ``before[k]`` is the motion UAV ``k`` flies before its departure (when replanning: the
    rest of its old leg, holding loops included); every other UAV keeps clear of it. The
    decider's choice (the cheapest, conflicts aside) is timed UAV after UAV so that
    each keeps clear of those before it (:func:`uavplan.retiming.schedule_team`'s
    prioritized planning in time), and the result is checked exactly
    (:func:`uavplan.separation.check_team`). Where conflicts remain, up to
    :data:`REROUTE_PASSES` more passes follow, each keeping the reroutes of the one before;
    the first times the UAVs in the same order (those that could not be placed are
    rerouted around the UAVs they met: one pass, where timing them first instead moved the
    conflict to the UAVs they met, in the paper mission's replans), each later one times
    first the UAVs the pass before could not place or left in conflict. A UAV that
    cannot be timed on its path is rerouted around where the others are when it passes
    (a timed A*, its new path offered as a candidate), and a holding one among them flies
    its loops faster (:data:`HOLD_SLACK`). If conflicts still remain, the same is tried at
    a later ETA (:data:`ETA_STEPS`: it gives the UAVs speed slack, but makes every holding
    UAV fly more loops), from the candidates as they were before the repair (each ETA
    reroutes into its own copy of them, :meth:`CandidateSets.fork`, so the ETAs do not
    depend on each other). The first conflict-free plan is returned, else the one with the
    fewest conflicting pairs (then the cheapest), with the candidates its choice indexes.

    ``decide(later, cands)`` is the decider's choice among ``cands`` (at the ETA ``later``,
    or the earliest when ``None``), ``fly(decision, cands)`` the flights of a decision.
    ``bounds`` may give, per target node, a lower bound of each node's cost to it (the
    planner's), for the timed searches.
    """
    heuristic = _timed_heuristic(query.mesh, bounds or {})
    before = [None] * len(cands) if before is None else list(before)
    earliest = decide(None, cands)
    levels = [None]
    if earliest.eta_s is not None:
        span = earliest.eta_s - min(f.departure_s for f in fly(earliest, cands))
        levels += [earliest.eta_s + step * span for step in ETA_STEPS[1:]]

    nodes = sum(len(cands[i][a].nodes) for i, a in enumerate(earliest.choice)
                if a is not None)

    moot = [Flag() for _ in levels]  # set once an earlier ETA is separated

    def at_eta(j: int) -> tuple | None:
        """The passes at ETA ``j`` (``None`` for a later one that is moot: an earlier one
        is separated, or the deadline has come); once separated they make the later ETAs
        moot."""
        if j and (moot[j]() or stop()):
            return None
        own = cands.fork()
        decision = earliest if levels[j] is None else decide(levels[j], own)
        found = _at_eta(query, own, decision, lambda d: fly(d, own), separation_km,
                        stop | moot[j], ids, before, profiles, heuristic)
        if not found[0][0]:
            for flag in moot[j + 1:]:
                flag.set()
        return found

    # a large team's ETAs on the pool: each thread takes the next ETA when it is free
    best = None
    for found in S.on_threads(at_eta, range(len(levels)), nodes >= SPECULATE_NODES):
        if found is not None and (best is None or found[0] < best[0]):
            best = found
        if not best[0][0] or stop():
            break
    return best[1]


def warm_up() -> None:
    """Compile (or load from numba's cache) the space-time repair's kernels (the timing's
    first) with the argument types it gives them, as :func:`uavplan.exact.warm_up` does
    the searches'."""
    from .mesh import Mesh

    mesh = Mesh(2.0, 2.0, 1.0)
    track = np.array([[0.0, 0.0, 2.0], [1.0, 1.0, 2.0]])
    grid = ST.new_grid(0.0, 0.0, 1.0, 3, 3, 8, 0.0, 1.0, 2)
    knots = np.array([0.0, 1.0, 2.0])
    ST.schedule(knots, np.zeros((3, 2)), np.ones(2), np.full(2, 2.0), 0.0, 2.0, *grid, 1.0,
                0.5, np.zeros((3, 2), dtype=np.bool_))
    ST.add_samples(*grid, track, 1.0)
    h = S.node_cost_to_go(mesh.neighbor, mesh.cost, 8, np.zeros(mesh.n_nodes, dtype=np.bool_))
    skip = np.zeros(2, dtype=np.bool_)
    ST.timed_astar(mesh.neighbor, mesh.cost, mesh.step_km, mesh.nx, mesh.spacing_km, h, 0, -1,
                   8, 1, 0.0, 4.0, *grid, 1.0, 0.25, skip, skip, skip, 1.0, 100, 1.0, 1.0,
                   ST.search_work(mesh.n_nodes))
