"""Max-Min adaptive ACO (model §3): one colony per UAV, coupled through point pheromone."""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .. import _search as S
from .._arrays import sparse_zeros
from ..planners import PlannerResult, Query
from ..statuses import PlannerStatus
from ..stop import NEVER, Stop
from . import _kernels as K

__all__ = ["ColonyResult", "AntColonies", "step_cap", "cost_to_go_tables"]

#: Ant-steps (counted at the step cap) one kernel call may walk at most: a few ms of work
#: (the ants walk far fewer steps than the cap), so that a deadline is kept and the lanes'
#: threads, woken at every call, are not woken too often (a crowded solve: one call; at
#: half this budget it took two, and its speed-up on two threads was 1.42-1.66x instead
#: of 1.69-1.72x).
STEP_BUDGET = 2_000_000

_RULES = {
    "below-mean": K.RULE_BELOW_MEAN,
    "iteration-best": K.RULE_ITERATION_BEST,
    "global-best": K.RULE_GLOBAL_BEST,
}


@dataclass(frozen=True)
class ColonyResult:
    """What one colony found: its cheapest distinct paths and its history."""

    candidates: list[np.ndarray]  # node arrays, cheapest first
    candidate_costs: list[float]
    convergence: list[float]  # best cost after each iteration
    dead_ants: int
    iterations: int


#: Below this much work (targets x mesh nodes) the cost-to-go tables are built on one
#: thread: waking the thread pool would cost more than it saves. The colonies always use
#: every thread: their ants are spread evenly over the threads (SplitMix64 draws keyed by
#: colony and ant, so the result does not depend on the thread count).
PARALLEL_WORK = 2_000


def cost_to_go_tables(mesh, targets) -> tuple[np.ndarray, np.ndarray]:
    """The cost-to-go heuristic's tables: ``(ctg, slot)`` with ``ctg[slot[c]]`` the cost
    from each node to colony ``c``'s target (float32, the same whatever the heading: a
    view of one row per distinct target, not 8 copies), by one reverse Dijkstra per target
    over nodes (turns ignored)."""
    uniq, slot = np.unique(np.asarray(targets, dtype=np.int64), return_inverse=True)
    blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    cost_in, cheapest = S.incoming_cost(mesh.neighbor, mesh.cost)

    h = np.empty((len(uniq), mesh.n_nodes), dtype=np.float32)

    def search(row: int) -> None:  # each thread writes its own rows
        h[row] = S.node_cost_to_go_in(mesh.neighbor, cost_in, cheapest, uniq[row], blocked)

    S.on_threads(search, range(len(uniq)), len(uniq) * mesh.n_nodes >= PARALLEL_WORK)
    return np.broadcast_to(h[:, :, None], (*h.shape, 8)), slot.astype(np.int64)


def step_cap(nx: int, ny: int, shortest_steps: int = 0) -> int:
    """The most moves an ant may make before it counts as dead."""
    return int(min(nx * ny - 1, max(2 * (nx + ny), 4 * shortest_steps)))


class AntColonies:
    """The colonies of one team; the pheromone is kept between solves (warm start), per
    colony by its UAV's id, so that it survives UAVs leaving the team (arriving).

    A :class:`~uavplan.planners.Planner`: the ``aco`` (Max-Min) and ``ant-system``
    planners of the registry.

    Parameters
    ----------
    ants, iterations, alpha, beta, rho, q, tau_min, tau_max, candidates
        model §3 (the paper's §4 defaults).
    heuristic
        ``"paper"`` (Eq. 9) or ``"cost-to-go"``.
    deposit
        ``"below-mean"`` (the paper's rule 1), ``"iteration-best"`` or ``"global-best"``.
    max_min
        ``False`` gives the classic Ant System: every living ant deposits, no bounds.
    coupling
        Whether the colonies see each other's point pheromone (Eq. 10); ``False``: each
        colony walks as if alone.
    explore
        Cost-to-go heuristic only: ``eta = 1 / (regret + explore * c0)`` where ``regret`` is
        how much more the best path through a move costs than the best path from the node,
        and ``c0`` is the cheapest edge cost of the mesh.
    """

    def __init__(
        self,
        ants: int = 20,
        iterations: int = 20,
        alpha: float = 3.0,
        beta: float = 2.0,
        rho: float = 0.7,
        q: float = 10.0,
        tau_min: float = 0.1,
        tau_max: float = 10.0,
        candidates: int = 4,
        heuristic: str = "cost-to-go",
        deposit: str = "below-mean",
        max_min: bool = True,
        explore: float = 0.2,
        coupling: bool = True,
    ) -> None:
        self.ants = ants
        self.iterations = iterations
        self.alpha = alpha
        self.beta = beta
        self.rho = rho
        self.q = q
        self.tau_min = tau_min
        self.tau_max = tau_max
        self.candidates = candidates
        self.heuristic = heuristic
        self.deposit = deposit
        self.max_min = max_min
        self.explore = explore
        self.coupling = coupling
        self._tau: tuple | None = None  # (edge, point, flat tiles, nx) of colonies ids_
        self.ids_: tuple | None = None

    @classmethod
    def from_planner(cls, planner, max_min: bool = True,
                     coupling: bool = True) -> AntColonies:
        """Colonies set up from a scenario's ``planner`` block."""
        return cls(
            ants=planner.ants,
            iterations=planner.iterations,
            alpha=planner.alpha,
            beta=planner.beta,
            rho=planner.rho,
            q=planner.q,
            tau_min=planner.tau_min,
            tau_max=planner.tau_max,
            candidates=planner.candidates,
            heuristic=planner.heuristic,
            deposit=planner.deposit,
            max_min=max_min,
            coupling=coupling,
        )

    @property
    def name(self) -> str:
        """The planner's label in results: ``aco/<heuristic>``, or ``ant-system``."""
        return f"aco/{self.heuristic}" if self.max_min else "ant-system"

    #: The colonies' paths share nodes: ``plan_team`` repairs conflicts after them.
    repairs = True

    def clear(self) -> None:
        """Forget the pheromone; the next solve starts cold."""
        self._tau = None
        self.ids_ = None

    @property
    def tau_edge_(self) -> np.ndarray | None:
        """The edge pheromone after the last solve, ``[colony, node, heading]`` (written out
        whole: the kernels keep the tiles nobody walked as one value each)."""
        return None if self._tau is None else self._written()[0]

    @property
    def tau_point_(self) -> np.ndarray | None:
        """The point pheromone after the last solve, ``[colony, node]`` (written out whole)."""
        return None if self._tau is None else self._written()[1]

    def warm_start(self, ids: tuple, tau_edge: np.ndarray, tau_point: np.ndarray) -> None:
        """Start the next solve's colonies ``ids`` from this pheromone (as if left by a solve)."""
        self._tau, self.ids_ = (tau_edge, tau_point, None, None), tuple(ids)

    def _written(self) -> tuple[np.ndarray, np.ndarray]:
        te, tp, flat, nx = self._tau
        if flat is not None:
            K.write_out(te, tp, flat, nx)
        return te, tp

    def _pheromone(self, ids: tuple, mesh) -> tuple:
        """The pheromone of colonies ``ids`` (edge, point, flat tiles): what each had after
        the last solve (warm start), flat at ``tau_max`` for a colony new to it or a
        changed mesh."""
        n_nodes, tiles = mesh.n_nodes, K.tile_count(mesh.nx, mesh.n_nodes)
        te, tp, flat, nx = self._tau or (None,) * 4
        if te is not None and (te.shape[1] != n_nodes or nx not in (None, mesh.nx)):
            te = None  # another mesh
        if te is not None and flat is None:  # given whole (warm_start): every tile written
            flat = np.full((len(self.ids_), tiles), -1.0, dtype=np.float32)
        if te is not None and self.ids_ == ids:
            self._tau = (te, tp, flat, mesh.nx)
            return te, tp, flat
        # the pages of a flat tile are never touched
        new = (sparse_zeros((len(ids), n_nodes, 8), np.float32),
               sparse_zeros((len(ids), n_nodes), np.float32),
               np.full((len(ids), tiles), self.tau_max, dtype=np.float32))
        if te is not None:
            row = {key: k for k, key in enumerate(self.ids_)}
            for c, key in enumerate(ids):
                if key in row:
                    for was, now in zip((te, tp, flat), new, strict=True):
                        now[c] = was[row[key]]
        self._tau, self.ids_ = (*new, mesh.nx), ids
        return new

    def plan(self, query: Query, rng: np.random.Generator, stop: Stop = NEVER) -> PlannerResult:
        """The :class:`~uavplan.planners.Planner` protocol: :meth:`solve` the query, each
        colony warm-started from the pheromone its UAV (by id) had after the last plan."""
        starts, targets = query.starts, query.targets
        ctg = slot = None
        if self.heuristic == "cost-to-go":
            ctg, slot = cost_to_go_tables(query.mesh, targets)
        results, timed_out = self.solve(query.mesh, starts, query.headings, targets,
                                        query.turn, rng, ctg, slot, stop=stop, ids=query.ids)
        # start == target after snapping: nothing to search
        paths = tuple((np.array([s]),) if s == t else tuple(r.candidates)
                      for s, t, r in zip(starts, targets, results, strict=True))
        return PlannerResult(
            status=PlannerStatus.TIMEOUT if timed_out else PlannerStatus.APPROXIMATE,
            paths=paths,
            convergence=tuple(tuple(r.convergence) for r in results),
            dead_ants=tuple(r.dead_ants for r in results),
            bounds={} if ctg is None else {int(t): ctg[slot[c], :, 0]
                                           for c, t in enumerate(targets)},
        )

    def solve(
        self,
        mesh,
        starts: np.ndarray,
        heads: np.ndarray,
        targets: np.ndarray,
        turn: int,
        rng: np.random.Generator,
        ctg: np.ndarray | None = None,
        ctg_slot: np.ndarray | None = None,
        stop: Stop = NEVER,
        ids: tuple | None = None,
    ) -> tuple[list[ColonyResult], bool]:
        """Run the colonies from ``starts`` (headings ``heads``, -1 for free) to ``targets``.

        ``ctg[slot]`` is the cost-to-go towards each distinct target and ``ctg_slot[c]`` the
        slot of colony ``c`` (the cost-to-go heuristic's tables; built by
        :func:`cost_to_go_tables` when omitted). The run stops early when ``stop()`` turns
        true (it is asked between kernel calls). ``ids`` name the colonies (UAV ids): a
        colony whose id was in the last solve starts from the pheromone it ended with
        (by default colony ``c`` is ``c``). Returns the per-colony results and whether
        ``stop`` cut the run short.
        """
        n_col = len(starts)
        starts = np.asarray(starts, dtype=np.int64)
        heads = np.asarray(heads, dtype=np.int64)
        targets = np.asarray(targets, dtype=np.int64)
        te, tp, flat = self._pheromone(tuple(range(n_col)) if ids is None else tuple(ids),
                                       mesh)
        if self.heuristic == "cost-to-go":
            heur = K.HEUR_COST_TO_GO
            if ctg is None:
                ctg, ctg_slot = cost_to_go_tables(mesh, targets)
            c0 = float(mesh.cost.min())  # the cheapest edge (a missing one is inf)
            c0 = c0 if np.isfinite(c0) else 0.0
            eps = self.explore * (c0 if c0 > 0 else mesh.spacing_km * 1e-3)
            gap = mesh.xy(starts) - mesh.xy(targets)
            shortest = int(np.hypot(gap[:, 0], gap[:, 1]).max() / mesh.spacing_km)
        else:
            heur, eps, shortest = K.HEUR_PAPER, 0.0, 0
            ctg = np.zeros((1, 1, 8), dtype=np.float32)
            ctg_slot = np.zeros(n_col, dtype=np.int64)
        max_steps = step_cap(mesh.nx, mesh.ny, shortest)
        n_keep = self.candidates
        m = self.ants
        walks = (
            np.zeros((numba.get_num_threads(), mesh.n_nodes), dtype=np.int64),  # visit marks
            np.zeros((n_col, m, max_steps + 1), dtype=np.int32),
            np.zeros((n_col, m), dtype=np.int64),
            np.zeros((n_col, m)),
        )
        cand_costs = np.full((n_col, n_keep), np.inf)
        found = (
            np.zeros((n_col, n_keep, max_steps + 1), dtype=np.int32),
            np.zeros((n_col, n_keep), dtype=np.int64),
            cand_costs,
            np.zeros(n_col, dtype=np.int64),  # dead ants
            np.empty((self.iterations, n_col)),  # convergence
        )
        rule = _RULES[self.deposit] if self.max_min else K.RULE_ALL
        graph = (mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km)
        team = (starts, heads, targets, turn)
        steer = (heur, ctg, ctg_slot, eps, self.alpha, self.beta, self.coupling)
        pheromone = K.pheromone_state(te, tp, mesh.nx, flat)
        rules = (self.rho, self.q, self.tau_min, self.tau_max, rule, self.max_min)
        seeds = rng.integers(0, 2**64, size=self.iterations, dtype=np.uint64)
        # one kernel call walks at most about STEP_BUDGET ant-steps (several iterations when
        # they are small, a batch of an iteration's ants when it is large), so that a
        # stop condition or Ctrl-C is seen in time
        per_iteration = n_col * m * max_steps
        if per_iteration <= STEP_BUDGET:
            per_call, batch = STEP_BUDGET // per_iteration, m
        else:
            per_call, batch = 1, max(1, STEP_BUDGET // (n_col * max_steps))
        timed_out = False
        done = 0
        while done < self.iterations and not timed_out:
            if done > 0 and stop():
                timed_out = True
                break
            it = done
            done = min(self.iterations, it + per_call)
            for a0 in range(0, m, batch):
                a1 = min(m, a0 + batch)
                K.colony_iterations(graph, team, steer, pheromone, rules, walks, found,
                                    (seeds[it:done], it, a0, a1, a1 == m))
                if a1 < m and stop():
                    timed_out = True
                    break
        cand_paths, cand_lens, _, dead, convergence = found
        results = []
        for c in range(n_col):
            ok = np.isfinite(cand_costs[c])
            results.append(
                ColonyResult(
                    candidates=[cand_paths[c, k, : cand_lens[c, k]].astype(np.int64)
                                for k in np.flatnonzero(ok)],
                    candidate_costs=cand_costs[c, ok].tolist(),
                    convergence=convergence[:done, c].tolist(),
                    dead_ants=int(dead[c]),
                    iterations=done,
                )
            )
        return results, timed_out
