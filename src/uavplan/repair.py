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

from collections.abc import Callable

import numpy as np

from . import exact
from .candidates import CandidateSets
from .coordination import Decision
from .planners import Query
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
