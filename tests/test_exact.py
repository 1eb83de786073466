"""The exact planner against a brute force over all simple turn-constrained paths."""

from __future__ import annotations

import itertools
import math

import naive
import numba
import numpy as np
import pytest

from uavplan import _search as S
from uavplan.exact import optimal_path, optimal_paths, prioritized, prioritized_orders
from uavplan.mesh import Mesh
from uavplan.stop import Deadline
from uavplan.threats import ThreatDisc


def _random_case(size, seed):
    rng = np.random.default_rng(seed)
    threats = [ThreatDisc(*rng.uniform(0, size - 1, 2), rng.uniform(0.8, 2.5),
                          rng.uniform(1.0, 3.0)) for _ in range(rng.integers(1, 4))]
    mesh = Mesh(size - 1, size - 1, 1.0, threats, 0.75)
    start, target = (int(x) for x in rng.choice(mesh.n_nodes, 2, replace=False))
    return mesh, start, target, rng


def _check_optimal(mesh, start, head, target, turn, blocked=None):
    path = optimal_path(mesh, start, head, target, turn, blocked)
    best, _ = naive.brute_force_optimum(mesh.neighbor, mesh.cost, start, head, target, turn,
                                        blocked)
    if best == math.inf:
        assert len(path) == 0
        return None
    naive.check_path(mesh.neighbor, mesh.nx, path, start, target, turn, head)
    if blocked is not None:
        assert not blocked[path[1:-1]].any()
    assert naive.path_cost(mesh.cost, path, mesh.nx) == pytest.approx(best, rel=1e-12)
    return path


@pytest.mark.parametrize("size", [4, 5, 6])
@pytest.mark.parametrize("turn", [1, 2])
@pytest.mark.parametrize("headed", [False, True])
def test_exact_matches_brute_force(size, turn, headed):
    found = 0
    for seed in range(8):
        mesh, start, target, rng = _random_case(size, 1000 * size + 10 * turn + seed)
        head = int(rng.integers(0, 8)) if headed else -1
        found += _check_optimal(mesh, start, head, target, turn) is not None
    assert found > 0


@pytest.mark.parametrize("turn", [1, 2])
def test_exact_matches_brute_force_around_blocked_nodes(turn):
    for seed in range(8):
        mesh, start, target, rng = _random_case(6, 77 + seed)
        blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
        blocked[rng.choice(mesh.n_nodes, 6, replace=False)] = True
        blocked[[start, target]] = False
        _check_optimal(mesh, start, int(rng.integers(-1, 8)), target, turn, blocked)


def test_can_reach_matches_twin():
    """The connectivity test that spares a hopeless search agrees with a plain search, on
    masks dense enough to wall targets in."""
    walled = 0
    for seed in range(30):
        mesh, start, target, rng = _random_case(8, 500 + seed)
        blocked = rng.random(mesh.n_nodes) < 0.4
        blocked[start] = False
        got = S.can_reach(mesh.neighbor, mesh.cost, start, target, blocked)
        assert got == naive.can_reach(mesh.neighbor, mesh.cost, start, target, blocked)
        if not got:
            walled += 1
            assert len(optimal_path(mesh, start, -1, target, 2, blocked)) == 0
    assert 0 < walled < 30


def test_turning_back_without_revisiting_the_start():
    # heading north from (3, 0) with 45-degree turns, the target (4, 0) next door: the
    # cheapest turn-constrained walk loops back through the start, which is not allowed
    mesh = Mesh(4, 4, 1.0, [], 0.75)
    start, target = mesh.node_at(3, 0), mesh.node_at(4, 0)
    path = _check_optimal(mesh, start, 2, target, 1)
    assert path is not None and len(path) > 3


def test_unreachable_target_gives_an_empty_path():
    # in the corner, heading west with 45-degree turns: every allowed move leaves the region
    mesh = Mesh(4, 4, 1.0, [], 0.75)
    assert len(optimal_path(mesh, 0, 4, mesh.n_nodes - 1, 1)) == 0


def test_prioritized_paths_are_flyable_and_disjoint(paper, paper_mesh):
    mesh = paper_mesh
    starts = [mesh.node_at(*u.start_km) for u in paper.uavs]
    targets = [mesh.node_at(*u.target_km) for u in paper.uavs]
    heads = [-1, 2, 1]
    paths = prioritized(mesh, starts, heads, targets, 1)
    for p, s, h, t in zip(paths, starts, heads, targets, strict=True):
        naive.check_path(mesh.neighbor, mesh.nx, p, s, t, 1, h)
    for i in range(3):
        for j in range(i + 1, 3):
            assert not set(paths[i].tolist()) & set(paths[j].tolist())


def test_prioritized_follows_the_order_given():
    """Two UAVs on the two diagonals: the first in the order flies its own optimum (the
    other's start and target aside), the second goes round its path."""
    mesh = Mesh(12, 12, 1.0, [], 0.75)
    starts = [mesh.node_at(0, 0), mesh.node_at(0, 12)]
    targets = [mesh.node_at(12, 12), mesh.node_at(12, 0)]
    heads = [-1, -1]
    for first, second in ((0, 1), (1, 0)):
        paths = prioritized(mesh, starts, heads, targets, 1, [first, second])
        ends = np.zeros(mesh.n_nodes, dtype=np.bool_)
        ends[[starts[second], targets[second]]] = True
        assert paths[first].tolist() == optimal_path(mesh, starts[first], -1, targets[first], 1,
                                                     ends).tolist()
        assert len(paths[first]) == 13  # the diagonal
        assert not set(paths[0].tolist()) & set(paths[1].tolist())
        alone = optimal_path(mesh, starts[second], -1, targets[second], 1)
        assert naive.path_cost(mesh.cost, paths[second], mesh.nx) > \
            naive.path_cost(mesh.cost, alone, mesh.nx)


@pytest.mark.parametrize("threads", [1, 2])
def test_parallel_searches_equal_the_serial_ones(threads):
    """The exact planner's searches and the prioritized plans in several orders, run on
    numba's threads, give what one search after another gives, in the order asked."""
    mesh = Mesh(12, 12, 1.0, [ThreatDisc(5.0, 7.0, 1.5, 1.0)], 0.75)
    starts = [mesh.node_at(0, 0), mesh.node_at(0, 12), mesh.node_at(0, 6)]
    targets = [mesh.node_at(12, 12), mesh.node_at(12, 0), mesh.node_at(12, 6)]
    heads = [-1, 1, -1]
    before = numba.get_num_threads()
    numba.set_num_threads(threads)
    try:
        alone = optimal_paths(mesh, starts, heads, targets, 1)
        orders = [list(o) for o in itertools.permutations(range(3))]
        orders.append(orders[0])  # asked twice
        plans = prioritized_orders(mesh, starts, heads, targets, 1, orders)
        skipped = prioritized_orders(mesh, starts, heads, targets, 1, orders, Deadline(0.0))
    finally:
        numba.set_num_threads(before)
    assert [p.tolist() for p in alone] == [
        optimal_path(mesh, s, h, t, 1).tolist()
        for s, h, t in zip(starts, heads, targets, strict=True)]
    want = [[p.tolist() for p in prioritized(mesh, starts, heads, targets, 1, o)]
            for o in orders]
    assert [[p.tolist() for p in paths] for paths in plans] == want
    assert len({str(w) for w in want}) > 1  # the orders do give different plans
    assert skipped == [None] * len(orders)
