"""Exact planning on the turn-constrained mesh, and the prioritized multi-UAV baseline.

The optimal single-UAV path is found by a reverse A* over (node, heading) states
(:func:`uavplan._search.astar_path`). A walk in that state graph may revisit a node
(a loop that turns the UAV round); when it does, a depth-first branch and bound over
simple paths, bounded by the exact cost-to-go, searches for the best path without
revisits, within :data:`BNB_BUDGET` expansions.
"""

from __future__ import annotations

import numpy as np

from . import _search as S
from .planners import PlannerResult, Query
from .statuses import PlannerStatus
from .stop import NEVER, Stop

__all__ = ["optimal_path", "optimal_paths", "prioritized", "prioritized_orders",
           "priority_order", "BNB_BUDGET", "ExactPlanner", "PrioritizedPlanner"]

#: Node expansions the simple-path branch and bound may spend when the best walk revisits
#: a node; past it the best simple path found so far is returned, its optimality unproven.
BNB_BUDGET = 20_000


def optimal_path(mesh, start, heading, target, turn, blocked=None) -> np.ndarray:
    """The cheapest simple path from ``start`` (with ``heading``, -1 free) to ``target``.

    Returns its nodes, or an empty array when the target cannot be reached. Nodes with
    ``blocked`` set are avoided (except the start and the target).
    """
    start, target = int(start), int(target)
    if start == target:
        return np.array([start], dtype=np.int64)
    if blocked is None:
        blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    elif not S.can_reach(mesh.neighbor, mesh.cost, start, target, blocked):
        return np.empty(0, dtype=np.int64)
    path = S.astar_path(mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km,
                        1.0 - mesh.threat_weight, start, int(heading), target, turn, blocked)
    if len(path) == 0 or len(np.unique(path)) == len(path):
        return path
    ctg = S.cost_to_go(mesh.neighbor, mesh.cost, target, turn, blocked)
    return S.simple_bnb(mesh.neighbor, mesh.cost, ctg, start, int(heading), target, turn,
                       blocked, BNB_BUDGET)


def optimal_paths(mesh, starts, heads, targets, turn) -> list[np.ndarray]:
    """:func:`optimal_path` of each UAV alone (the ``exact`` planner), in parallel."""
    return S.on_threads(lambda job: optimal_path(mesh, *job, turn),
                       list(zip(starts, heads, targets, strict=True)))


def priority_order(mesh, starts, targets) -> list[int]:
    """Longest straight-line trip first (it has the fewest good alternatives); ties by index."""
    dist = np.hypot(*(mesh.xy(np.asarray(targets)) - mesh.xy(np.asarray(starts))).T)
    return sorted(range(len(starts)), key=lambda i: (-dist[i], i))


def prioritized(mesh, starts, heads, targets, turn: int, order=None) -> list[np.ndarray]:
    """Plan UAVs optimally one after another (in ``order``, by default
    :func:`priority_order`'s), each avoiding the nodes of those before it.

    The nodes of already-planned UAVs are forbidden, except common starts and common
    targets; so are the starts and targets of the UAVs still to come, which they cannot
    avoid. A UAV that cannot reach its target that way gets its best path without the
    second rule, or else its unconstrained optimum (the shared nodes are then reported as
    conflicts).
    """
    blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    ends = np.zeros(mesh.n_nodes, dtype=np.bool_)
    ends[np.asarray(starts, dtype=np.int64)] = True
    ends[np.asarray(targets, dtype=np.int64)] = True
    paths: list[np.ndarray] = [np.empty(0, dtype=np.int64)] * len(starts)
    for i in priority_order(mesh, starts, targets) if order is None else order:
        path = np.empty(0, dtype=np.int64)
        for mask in (blocked | ends, blocked.copy()):
            mask[int(starts[i])] = False
            mask[int(targets[i])] = False
            path = optimal_path(mesh, starts[i], heads[i], targets[i], turn, mask)
            if len(path):
                break
        if len(path) == 0:
            path = optimal_path(mesh, starts[i], heads[i], targets[i], turn)
        paths[i] = path
        blocked[path] = True
    return paths


def prioritized_orders(mesh, starts, heads, targets, turn, orders,
                       stop: Stop = NEVER) -> list[list[np.ndarray] | None]:
    """:func:`prioritized` in each of ``orders``, in parallel (an order given twice is
    planned once). An order not yet started when ``stop()`` turns true is skipped
    (``None``)."""
    keys = [tuple(map(int, by)) for by in orders]
    distinct = list(dict.fromkeys(keys))

    def plan(by):
        if stop():
            return None
        return prioritized(mesh, starts, heads, targets, turn, list(by))

    found = dict(zip(distinct, S.on_threads(plan, distinct), strict=True))
    return [found[k] for k in keys]


def _one_candidate(query: Query, paths, status: PlannerStatus) -> PlannerResult:
    """A result of one path (or none) per UAV; its convergence is that path's cost."""
    return PlannerResult(
        status=status,
        paths=tuple((q,) if len(q) else () for q in paths),
        convergence=tuple((query.mesh.path_cost(q),) if len(q) else () for q in paths),
        dead_ants=(0,) * len(paths),
    )


class ExactPlanner:
    """The ``exact`` planner: each UAV's optimal path on its own, conflicts ignored (the
    lower bound of the team cost)."""

    name = "exact"
    repairs = False

    def plan(self, query: Query, rng: np.random.Generator, stop: Stop = NEVER) -> PlannerResult:
        paths = optimal_paths(query.mesh, query.starts, query.headings, query.targets,
                              query.turn)
        return _one_candidate(query, paths, PlannerStatus.EXACT)

    def clear(self) -> None:
        """Nothing is learned between queries."""


class PrioritizedPlanner:
    """The ``prioritized`` planner: UAVs planned optimally one after another, longest trip
    first, each avoiding the nodes of those before it (:func:`prioritized`)."""

    name = "prioritized"
    repairs = False

    def plan(self, query: Query, rng: np.random.Generator, stop: Stop = NEVER) -> PlannerResult:
        paths = prioritized(query.mesh, query.starts, query.headings, query.targets,
                            query.turn)
        return _one_candidate(query, paths, PlannerStatus.APPROXIMATE)

    def clear(self) -> None:
        """Nothing is learned between queries."""


def warm_up() -> None:
    """Compile (or load from numba's cache) the exact searches' kernels, with the argument
    types planning gives them: a mission calls this before its clock starts, so that no
    replan's compute time counts their compilation (the pre-plan does not always need
    them: the conflict repair's reroutes do)."""
    from .mesh import Mesh

    mesh = Mesh(2.0, 2.0, 1.0)
    blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    blocked[4] = True
    optimal_path(mesh, 0, -1, 8, 1, blocked)
    ctg = S.cost_to_go(mesh.neighbor, mesh.cost, 8, 1, blocked)
    S.simple_bnb(mesh.neighbor, mesh.cost, ctg, 0, -1, 8, 1, blocked, BNB_BUDGET)
