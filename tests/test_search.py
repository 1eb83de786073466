"""The exact searches' numba kernels agree with their slow twins in ``naive.py``."""

from __future__ import annotations

import naive
import numba
import numpy as np
import pytest

from uavplan import _search as S
from uavplan.aco.colony import cost_to_go_tables
from uavplan.mesh import Mesh, allowed_turn
from uavplan.threats import ThreatDisc


@pytest.fixture(scope="module")
def mesh():
    return Mesh(6, 5, 1.0, [ThreatDisc(2.6, 2.4, 1.7, 2.0)])


def _blocked(mesh, rng, k):
    blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    blocked[rng.choice(mesh.n_nodes, k, replace=False)] = True
    return blocked


@pytest.mark.parametrize("turn", [1, 2, 3, 4])
@pytest.mark.parametrize("with_blocked", [False, True])
def test_cost_to_go_and_astar_match_the_twin(mesh, turn, with_blocked):
    """The reverse Dijkstra's table is the twin's; A* from any start and heading finds a
    path whose cost is the least cost out of that start by the twin's table of paths that
    do not pass through the start again."""
    rng = np.random.default_rng(turn)
    blocked = _blocked(mesh, rng, 8) if with_blocked else np.zeros(mesh.n_nodes, np.bool_)
    searched = 0
    for target in (0, mesh.n_nodes - 1, 17):
        blocked[target] = False
        got = S.cost_to_go(mesh.neighbor, mesh.cost, target, turn, blocked)
        want = naive.cost_to_go(mesh.neighbor, mesh.cost, target, turn, blocked)
        assert np.array_equal(got, want)
        for start in range(0, mesh.n_nodes, 5):
            if start == target or blocked[start]:
                continue
            away = blocked.copy()
            away[start] = True
            again = naive.cost_to_go(mesh.neighbor, mesh.cost, target, turn, away)
            for head in (-1, 0, 3, 6):
                best = min((mesh.cost[start, d] + again[mesh.neighbor[start, d], d]
                            for d in range(8) if mesh.neighbor[start, d] >= 0
                            and not blocked[mesh.neighbor[start, d]]
                            and allowed_turn(head, d, turn)), default=np.inf)
                path = S.astar_path(mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km, 0.25,
                                    start, head, target, turn, blocked)
                if not np.isfinite(best):
                    assert len(path) == 0
                    continue
                searched += 1
                assert path[0] == start and path[-1] == target
                assert naive.path_cost(mesh.cost, path, mesh.nx) == pytest.approx(best, rel=1e-12)
    assert searched > 10


@pytest.mark.parametrize("threat_weight", [0.75, 1.0])
def test_node_cost_to_go_matches_twin(threat_weight):
    """Bit for bit, with moves through threats far dearer than the buckets reach (they
    wait in the heap) and, at threat weight 1, moves that cost nothing (the heap alone)."""
    threats = [ThreatDisc(2.6, 2.4, 1.7, 2.0), ThreatDisc(9.0, 6.0, 2.5, 1.0)]
    mesh = Mesh(14, 11, 0.5, threats, threat_weight, keep_out_per_km=1e6)
    assert (mesh.cost.min() > 0) == (threat_weight < 1)
    rng = np.random.default_rng(1)
    for mask in (np.zeros(mesh.n_nodes, dtype=np.bool_), _blocked(mesh, rng, 60)):
        for target in (0, 170, mesh.n_nodes - 1, *rng.integers(0, mesh.n_nodes, 3)):
            got = S.node_cost_to_go(mesh.neighbor, mesh.cost, target, mask)
            want = naive.node_cost_to_go(mesh.neighbor, mesh.cost, target, mask)
            assert np.array_equal(got, want)


@pytest.mark.parametrize("threads", [1, 2])
def test_cost_to_go_tables_on_threads_are_the_searches_alone(paper_mesh, threads):
    """The colonies' heuristic tables, built on numba's threads, row by row equal the
    search towards each target on one thread, whatever the thread count."""
    targets = np.array([4000, 17, 4000, 2500], dtype=np.int64)
    before = numba.get_num_threads()
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    try:
        ctg, slot = cost_to_go_tables(paper_mesh, targets)
    finally:
        numba.set_num_threads(before)
    blocked = np.zeros(paper_mesh.n_nodes, dtype=np.bool_)
    for c, target in enumerate(targets):
        want = S.node_cost_to_go(paper_mesh.neighbor, paper_mesh.cost, target, blocked)
        assert np.array_equal(ctg[slot[c], :, 3], want.astype(np.float32))
