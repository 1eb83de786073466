"""Max-Min adaptive ACO (SPEC §3): one colony per UAV, coupled through point pheromone."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numba
import numpy as np

from . import _kernels as K

__all__ = ["ColonyResult", "AntColonies", "step_cap"]

#: Ant-steps (counted at the step cap) one kernel call may walk at most.
STEP_BUDGET = 200_000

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


#: Below this much work (e.g. targets x mesh nodes of the cost-to-go) a kernel runs on
#: one thread: waking the thread pool would cost more than it saves. The colonies always
#: use every thread: their ants are spread evenly over the threads (SplitMix64 draws
#: keyed by colony and ant, so the result does not depend on the thread count).
PARALLEL_WORK = 2_000


@contextmanager
def threads_for(work: int):
    """Use one numba thread for small kernels, all of them otherwise."""
    if work >= PARALLEL_WORK or numba.get_num_threads() == 1:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(before)


def step_cap(nx: int, ny: int, shortest_steps: int = 0) -> int:
    """The most moves an ant may make before it counts as dead."""
    return int(min(nx * ny - 1, max(2 * (nx + ny), 4 * shortest_steps)))


class AntColonies:
    """The colonies of one team; the pheromone is kept between solves (warm start).

    Parameters
    ----------
    ants, iterations, alpha, beta, rho, q, tau_min, tau_max, candidates
        SPEC §3 (the paper's §4 defaults).
    heuristic
        ``"paper"`` (Eq. 9) or ``"cost-to-go"``.
    deposit
        ``"below-mean"`` (the paper's rule 1), ``"iteration-best"`` or ``"global-best"``.
    max_min
        ``False`` gives the classic Ant System: every living ant deposits, no bounds.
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
        self.tau_edge_: np.ndarray | None = None
        self.tau_point_: np.ndarray | None = None

    @classmethod
    def from_planner(cls, planner, max_min: bool = True) -> AntColonies:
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
        )

    def clear(self) -> None:
        """Forget the pheromone; the next solve starts cold."""
        self.tau_edge_ = None
        self.tau_point_ = None

    def _pheromone(self, n_col: int, n_nodes: int) -> tuple[np.ndarray, np.ndarray]:
        te, tp = self.tau_edge_, self.tau_point_
        if te is None or te.shape != (n_col, n_nodes, 8):
            te = np.empty((n_col, n_nodes, 8), dtype=np.float32)
            tp = np.empty((n_col, n_nodes), dtype=np.float32)
            K.fill(te, tp, self.tau_max)
            self.tau_edge_, self.tau_point_ = te, tp
        return te, tp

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
        deadline: float | None = None,
    ) -> tuple[list[ColonyResult], bool]:
        """Run the colonies from ``starts`` (headings ``heads``, -1 for free) to ``targets``.

        ``ctg[slot]`` is the cost-to-go towards each distinct target (needed by the
        cost-to-go heuristic), ``ctg_slot[c]`` the slot of colony ``c``. Stops early at
        ``deadline`` (a ``time.perf_counter()`` value). Returns the per-colony results and
        whether the deadline cut the run short.
        """
        n_col = len(starts)
        starts = np.asarray(starts, dtype=np.int64)
        heads = np.asarray(heads, dtype=np.int64)
        targets = np.asarray(targets, dtype=np.int64)
        te, tp = self._pheromone(n_col, mesh.n_nodes)
        if self.heuristic == "cost-to-go":
            heur = K.HEUR_COST_TO_GO
            finite = mesh.cost[np.isfinite(mesh.cost)]
            c0 = float(finite.min()) if finite.size else 0.0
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
        paths = np.zeros((n_col, m, max_steps + 1), dtype=np.int32)
        lens = np.zeros((n_col, m), dtype=np.int64)
        costs = np.zeros((n_col, m))
        cand_paths = np.zeros((n_col, n_keep, max_steps + 1), dtype=np.int32)
        cand_lens = np.zeros((n_col, n_keep), dtype=np.int64)
        cand_costs = np.full((n_col, n_keep), np.inf)
        rule = _RULES[self.deposit] if self.max_min else K.RULE_ALL
        convergence = np.empty((self.iterations, n_col))
        dead = np.zeros(n_col, dtype=np.int64)
        total = tp.sum(axis=0, dtype=np.float64)  # the kernel sums it again after an update
        visited = np.zeros((numba.get_num_threads(), mesh.n_nodes), dtype=np.int64)
        seeds = rng.integers(0, 2**64, size=self.iterations, dtype=np.uint64)
        # one kernel call walks at most about STEP_BUDGET ant-steps (several iterations when
        # they are small, a batch of an iteration's ants when it is large), so that a
        # deadline or Ctrl-C is seen in time
        per_iteration = n_col * m * max_steps
        if per_iteration <= STEP_BUDGET:
            per_call, batch = STEP_BUDGET // per_iteration, m
        else:
            per_call, batch = 1, max(1, STEP_BUDGET // (n_col * max_steps))
        timed_out = False
        done = 0
        while done < self.iterations and not timed_out:
            if deadline is not None and done > 0 and time.perf_counter() > deadline:
                timed_out = True
                break
            it = done
            done = min(self.iterations, it + per_call)
            for a0 in range(0, m, batch):
                a1 = min(m, a0 + batch)
                K.colony_iterations(
                    mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km, starts, heads, targets,
                    heur, ctg, ctg_slot, eps, te, tp, total, n_col, self.alpha, self.beta,
                    turn, seeds[it:done], it, visited, paths, lens, costs, cand_paths,
                    cand_lens, cand_costs, dead, convergence, self.rho, self.q, self.tau_min,
                    self.tau_max, rule, self.max_min, a0, a1, a1 == m,
                )
                if a1 < m and deadline is not None and time.perf_counter() > deadline:
                    timed_out = True
                    break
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
