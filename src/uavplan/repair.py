"""Conflict repair: when the decider's choice still shares mesh nodes between UAVs, offer
it candidates that do not.

The repair takes the UAVs' candidates and adds more (:meth:`CandidateSets.offer`); the
decider, which it asks again after each round, chooses among all of them. In order:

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

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from . import _search as S
from . import _spacetime as ST
from . import exact, retiming
from . import separation as sep_mod
from .candidates import CandidateSets
from .coordination import Decision
from .planners import Query
from .smoothing import Trajectory
from .stop import Stop

__all__ = ["repair_conflicts", "EXTRA_ORDERS", "EXTRA_ORDERS_UAVS", "REROUTE_ROUNDS"]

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


def _stand_ins(query: Query, cands: CandidateSets, ids) -> list[str]:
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
    notes = _stand_ins(query, cands, ids)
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
    and its speed range."""

    trajectory: Trajectory | None
    departure_s: float
    arrival_s: float | None
    speed_range_mps: tuple[float, float]


@dataclass(frozen=True, eq=False)
class Separated:
    """The space-time repair's answer: the decision, each UAV's timetable (``None`` if it
    does not fly) and the team's conflicts flying them."""

    decision: Decision
    tables: list
    separation: sep_mod.Separation
    notes: list[str]


#: Rounds of the space-time repair at most (each: schedule in time, check, reroute).
SPACE_TIME_ROUNDS = 8
#: Later ETAs tried, as shares of the flight time to the earliest ETA.
ETA_STEPS = (0.0, 0.05, 0.1, 0.2)
#: Expansions a timed reroute may spend, per mesh node.
REROUTE_BUDGET_PER_NODE = 4


def _sample_grid(motions: list, radius: float):
    """An occupancy grid of ``motions`` (owner = index; ``None`` skipped)."""
    tracks = [(k, sep_mod.track(m, retiming.SAMPLE_S)) for k, m in enumerate(motions)
              if m is not None]
    pts = np.concatenate([t[:, 1:3] for _, t in tracks])
    lo, hi = pts.min(axis=0) - radius, pts.max(axis=0) + radius
    shape = np.maximum(np.ceil((hi - lo) / radius).astype(np.int64), 1)
    grid = ST.new_grid(lo[0], lo[1], radius, int(shape[0]), int(shape[1]), len(pts) + 1)
    for k, t in tracks:
        ST.add_samples(*grid, t, float(k))
    return grid


def _timed_reroute(query: Query, i: int, flown: Flown, grid, owners: int, radius: float,
                   separation_km: float, heuristic: dict) -> np.ndarray:
    """UAV ``i``'s cheapest path that keeps clear of where the others are when it passes,
    flying at its present speed; empty when there is none."""
    mesh = query.mesh
    target = int(query.targets[i])
    if target not in heuristic:
        blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
        heuristic[target] = S.node_cost_to_go(mesh.neighbor, mesh.cost, target, blocked)
    length = flown.trajectory.length_km
    s_per_km = (flown.arrival_s - flown.departure_s) / max(length, 1e-9)
    skip = np.zeros(owners, dtype=np.bool_)
    skip[i] = True
    start_xy = mesh.xy(int(query.starts[i]))
    target_xy = mesh.xy(target)
    ends = [(mesh.xy(int(s)), mesh.xy(int(t))) for s, t in zip(query.starts, query.targets,
                                                                  strict=True)]
    skip_start, skip_end = skip.copy(), skip.copy()
    for j, (s, t) in enumerate(ends):
        skip_start[j] |= bool(np.allclose(s, start_xy))
        skip_end[j] |= bool(np.allclose(t, target_xy))
    vmin = flown.speed_range_mps[0]
    half = retiming.SAMPLE_S / 2.0 + mesh.spacing_km * 1000.0 / (2.0 * vmin)
    path = ST.timed_astar(mesh.neighbor, mesh.cost, mesh.step_km, mesh.nx, mesh.spacing_km,
                          heuristic[target], int(query.starts[i]), int(query.headings[i]),
                          target, query.turn, flown.departure_s, s_per_km, *grid,
                          radius + mesh.spacing_km / 2.0, half, skip_start, skip_end,
                          separation_km, REROUTE_BUDGET_PER_NODE * mesh.n_nodes * 8)
    if len(path) == 0 or len(np.unique(path)) < len(path):
        return np.empty(0, dtype=np.int64)
    return path


SpaceTimeDecide = Callable[[list, np.ndarray, "float | None"], Decision]


def separate_in_space_time(query: Query, cands: CandidateSets, decide: SpaceTimeDecide,
                           fly: Callable[[Decision], list[Flown]], separation_km: float,
                           stop: Stop, ids, fixed: Sequence[np.ndarray] = ()) -> Separated:
    """Keep every pair of UAVs ``separation_km`` apart at every instant.

    Each round: the decider's choice is flown to timetables that keep the UAVs apart in
    time (:func:`uavplan.retiming.schedule_team`); its conflicts are checked exactly. Where
    some remain, the UAVs in them are rerouted around where the others are when they pass
    (a timed A*), their new paths offered to the decider, and the option pairs that
    conflicted are counted as conflicts (at ``planner.conflict_cost``) when it chooses
    again; when no reroute is new, the ETA is allowed later (:data:`ETA_STEPS`), which
    gives the UAVs speed slack to separate in time. The best round (fewest conflicting
    pairs, then cost) is returned.
    """
    n = len(cands)
    seeds: list[list[int | None]] = []
    learned: dict[tuple[int, int], int] = {}
    heuristic: dict[int, np.ndarray] = {}
    notes: list[str] = []
    level = 0
    first_eta = None
    best = None

    def matrix() -> np.ndarray:
        first = np.concatenate([[0], np.cumsum([len(c) for c in cands.sets])])
        conf = np.zeros((first[-1], first[-1]), dtype=np.int64)
        for (p, q), k in learned.items():
            conf[p, q] = conf[q, p] = k
        return conf, first

    decision = decide(seeds, matrix()[0], None)
    for _ in range(SPACE_TIME_ROUNDS):
        flown = fly(decision)
        trajs = [f.trajectory for f in flown]
        arrivals = [f.arrival_s if f.arrival_s is not None else f.departure_s for f in flown]
        tables, failed = retiming.schedule_team(
            trajs, [f.departure_s for f in flown], arrivals,
            [f.speed_range_mps for f in flown], separation_km, fixed, stop)
        motions = [t.motion(tr) if tr is not None else None
                   for t, tr in zip(tables, trajs, strict=True)]
        checked = sep_mod.check_team([*motions, *fixed], separation_km,
                                     [*ids, *range(n, n + len(fixed))])
        pairs = {v.uavs for v in checked.violations}
        cost = sum(cands[i][a].planning_cost for i, a in enumerate(decision.choice)
                   if a is not None)
        score = (len(pairs), cost)
        if best is None or score < best[0]:
            best = (score, Separated(decision, tables, checked, list(notes)))
        if not pairs or stop() or decision.eta_s is None:
            break
        if first_eta is None:
            first_eta = decision.eta_s
        # reroute the UAVs in conflicts, those the schedule could not place first
        index = {name: k for k, name in enumerate(ids)}
        involved = sorted({index[u] for p in pairs for u in p if u in index},
                          key=lambda i: (i not in failed, i))
        radius = separation_km + retiming.KNOT_KM / 2.0
        grid = _sample_grid([*motions, *fixed], radius)
        choice = list(decision.choice)
        added = False
        for i in involved:
            if stop() or flown[i].trajectory is None:
                break
            path = _timed_reroute(query, i, flown[i], grid, n + len(fixed), radius,
                                  separation_km, heuristic)
            if len(path):
                k, new = cands.offer(i, path)
                if new:
                    choice[i] = k
                    added = True
        _, first = matrix()
        for p in pairs:
            if all(u in index for u in p):
                a, b = (index[u] for u in p)
                if decision.choice[a] is not None and decision.choice[b] is not None:
                    key = (int(first[a] + decision.choice[a]), int(first[b] + decision.choice[b]))
                    learned[key] = learned.get(key, 0) + 1
        if added:
            seeds.append(choice)
        elif level + 1 < len(ETA_STEPS):
            level += 1
        else:
            break
        flight_s = first_eta - min(f.departure_s for f in flown)
        later = first_eta + ETA_STEPS[level] * flight_s if level else None
        decision = decide(seeds, matrix()[0], later)
    return best[1]
