"""The colonies' numba kernels agree exactly with their slow twins in ``naive.py`` (same
draws)."""

from __future__ import annotations

import math
import os

import naive
import numpy as np
import pytest
from conftest import cost_to_go_tables
from numba import njit, prange

from uavplan._arrays import sparse_zeros
from uavplan.aco import AntColonies
from uavplan.aco import _kernels as K
from uavplan.mesh import Mesh
from uavplan.threats import ThreatDisc

#: The update rules the walks-only calls pass (they do not update).
NO_UPDATE = (0.7, 10.0, 0.1, 10.0, K.RULE_BELOW_MEAN, True)

RULES = [K.RULE_BELOW_MEAN, K.RULE_ITERATION_BEST, K.RULE_GLOBAL_BEST, K.RULE_ALL]


@pytest.fixture(scope="module")
def mesh():
    """9 x 8 nodes, two threats: small enough for the twins, big enough for detours."""
    return Mesh(8, 7, 1.0, [ThreatDisc(3.5, 3.2, 2.5, 2.0), ThreatDisc(6.0, 5.0, 1.8, 1.3)])


def point_total(tau_p):
    """The kernels' input for Eq. 10: every colony's point pheromone summed, in float64."""
    return tau_p.sum(axis=0, dtype=np.float64)


def _team(mesh, turn):
    """Three colonies: free start, headed starts, two sharing a target."""
    n = mesh.n_nodes
    starts = np.array([0, 3, 9], dtype=np.int64)
    heads = np.array([-1, 2, 1], dtype=np.int64)
    targets = np.array([n - 1, n - 4, n - 1], dtype=np.int64)
    ctg, slot = cost_to_go_tables(mesh, targets, turn)
    return starts, heads, targets, ctg, slot


def _steer(team, heuristic, alpha, beta):
    """The kernels' ``steer`` tuple; the paper heuristic gets no cost-to-go tables."""
    _, _, _, ctg, slot = team
    if heuristic == K.HEUR_PAPER:
        return heuristic, np.zeros((1, 1, 8), dtype=np.float32), np.zeros_like(slot), 0.0, \
            alpha, beta, True
    return heuristic, ctg, slot, 0.05, alpha, beta, True


def _found(n_col, n_keep, max_steps, n_it):
    """Fresh candidate arrays and counters of :func:`colony_iterations`."""
    return (np.zeros((n_col, n_keep, max_steps + 1), dtype=np.int32),
            np.zeros((n_col, n_keep), dtype=np.int64), np.full((n_col, n_keep), np.inf),
            np.zeros(n_col, dtype=np.int64), np.full((n_it, n_col), np.nan))


def _walk(mesh, team, heuristic, tau_e, tau_p, alpha, beta, turn, seed, shape, visited, it,
          found=None):
    """One iteration's walks (``it``-th: its visit stamps), no update, by the kernel and
    by the twin; the kernel also merges the candidates into ``found``."""
    starts, heads, targets, _, _ = team
    n_col, n_ant, max_steps = shape
    walks = (visited, np.zeros((n_col, n_ant, max_steps + 1), dtype=np.int32),
             np.zeros((n_col, n_ant), dtype=np.int64), np.zeros((n_col, n_ant)))
    found = _found(n_col, 1, max_steps, it + 1) if found is None else found
    graph = (mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km)
    steer = _steer(team, heuristic, alpha, beta)
    K.colony_iterations(graph, (starts, heads, targets, turn), steer,
                        K.pheromone_state(tau_e, tau_p, mesh.nx), NO_UPDATE, walks, found,
                        (np.array([seed], dtype=np.uint64), it, 0, n_ant, False))
    twin = naive.walk_colonies(*graph, starts, heads, targets, *steer[:4], tau_e, tau_p,
                               n_col, alpha, beta, turn, np.uint64(seed), n_ant, max_steps)
    return walks, twin


def _as_walks(paths, lens, costs):
    return [[([int(x) for x in paths[c, a, : lens[c, a]]], float(costs[c, a]))
             for a in range(costs.shape[1])] for c in range(costs.shape[0])]


def _random_pheromone(rng, n_col, n_nodes):
    tau_e = rng.uniform(0.1, 10.0, (n_col, n_nodes, 8)).astype(np.float32)
    tau_p = rng.uniform(0.1, 10.0, (n_col, n_nodes)).astype(np.float32)
    return tau_e, tau_p


@pytest.mark.parametrize("heuristic", [K.HEUR_PAPER, K.HEUR_COST_TO_GO])
@pytest.mark.parametrize("n_col", [1, 3])
@pytest.mark.parametrize(("alpha", "beta", "turn"), [(3.0, 2.0, 1), (1.5, 0.7, 2)])
@pytest.mark.parametrize("lanes", [1, 2, 3])
def test_walk_matches_twin(mesh, heuristic, n_col, alpha, beta, turn, lanes):
    """Whatever the number of lanes the ants are spread over, the same walks."""
    rng = np.random.default_rng(7)
    team = [x[:n_col] if x.ndim == 1 else x for x in _team(mesh, turn)]
    tau_e, tau_p = _random_pheromone(rng, n_col, mesh.n_nodes)
    visited = np.zeros((lanes, mesh.n_nodes), dtype=np.int64)
    shape = (n_col, 16, 30)
    seen_alive = False
    for it in range(2):  # the second pass reuses the visited stamps of the first
        seed = rng.integers(0, 2**64, dtype=np.uint64)
        (_, paths, lens, costs), twin = _walk(mesh, team, heuristic, tau_e, tau_p, alpha,
                                              beta, turn, seed, shape, visited, it)
        assert _as_walks(paths, lens, costs) == twin
        seen_alive |= bool(np.isfinite(costs).any())
    assert seen_alive


def test_draws_match_twin():
    """The kernels' SplitMix64 draws are the twin's, bit for bit, and look uniform."""
    rng = np.random.default_rng(1)
    draws = []
    for seed in rng.integers(0, 2**64, size=20, dtype=np.uint64):
        for c, a in ((0, 0), (3, 17), (99, 19_999)):
            key = np.uint64(K.ant_key(seed, c, a))  # numba returns a Python int
            for k in (0, 1, 2, 1000):
                got = K.uniform(key, k)
                assert got == naive.uniform(int(seed), c, a, k)
                draws.append(got)
    draws = np.array(draws)
    assert draws.min() >= 0.0 and draws.max() < 1.0
    assert abs(draws.mean() - 0.5) < 0.05
    assert len(np.unique(draws)) == len(draws)


def test_walk_out_of_steps_is_dead(mesh):
    """An ant that runs out of steps is dead, in the kernel and in the twin."""
    rng = np.random.default_rng(3)
    team = _team(mesh, 1)
    tau_e, tau_p = _random_pheromone(rng, 3, mesh.n_nodes)
    visited = np.zeros((2, mesh.n_nodes), dtype=np.int64)
    # 5 steps cannot reach any target
    (_, paths, lens, costs), twin = _walk(mesh, team, K.HEUR_COST_TO_GO, tau_e, tau_p, 3.0,
                                          2.0, 1, 5, (3, 8, 5), visited, 0)
    assert np.isinf(costs).all()
    assert _as_walks(paths, lens, costs) == twin


def _iterate(mesh, team, heuristic, rng, n_col, n_ant=12, max_steps=40, lanes=2,
             found=None):
    """Random pheromone, and one iteration's walks on it (candidates merged into
    ``found``)."""
    tau_e, tau_p = _random_pheromone(rng, n_col, mesh.n_nodes)
    visited = np.zeros((lanes, mesh.n_nodes), dtype=np.int64)
    walks, _ = _walk(mesh, team, heuristic, tau_e, tau_p, 3.0, 2.0, 1,
                     rng.integers(0, 2**64, dtype=np.uint64), (n_col, n_ant, max_steps),
                     visited, 0, found)
    return tau_e, tau_p, walks


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("clamp", [True, False])
@pytest.mark.parametrize("heuristic", [K.HEUR_PAPER, K.HEUR_COST_TO_GO])
@pytest.mark.parametrize("lanes", [1, 2, 5])
def test_update_matches_twin(mesh, rule, clamp, heuristic, lanes):
    rng = np.random.default_rng(11 + rule)
    team = _team(mesh, 1)
    found = _found(3, 4, 40, 1)
    tau_e, tau_p, walks = _iterate(mesh, team, heuristic, rng, 3, lanes=lanes, found=found)
    cand_paths, cand_lens, cand_costs = found[:3]
    walks[3][2] = np.inf  # a colony whose ants all died deposits nothing
    cand_costs[2] = np.inf
    best = [([int(x) for x in cand_paths[c, 0, : cand_lens[c, 0]]], float(cand_costs[c, 0]))
            if np.isfinite(cand_costs[c, 0]) else None for c in range(3)]
    rho, q, lo, hi = 0.7, 10.0, 0.1, 10.0
    want_e, want_p = naive.update_pheromone(tau_e, tau_p, _as_walks(*walks[1:]), best, mesh.nx,
                                            rho, q, lo, hi, rule, clamp)
    K.update_pheromone(K.pheromone_state(tau_e, tau_p, mesh.nx), (rho, q, lo, hi, rule, clamp),
                       walks, found, mesh.nx)
    assert np.array_equal(tau_e, want_e)
    assert np.array_equal(tau_p, want_p)


@njit(parallel=True)
def _claim_counts(n_lanes, n_items):
    """How often each item is claimed, and by which lane first, when ``n_lanes`` lanes
    share ``n_items`` as the walks and the update do."""
    claims = np.empty(n_lanes * K.CLAIM_STRIDE, dtype=np.int64)
    K._reset_claims(claims, n_lanes, n_items)
    count = np.zeros(n_items, dtype=np.int64)
    owner = np.full(n_items, -1, dtype=np.int64)
    for lane in prange(n_lanes):
        i, k = K._next_claim(claims, lane, 0, n_lanes, n_items)
        while i >= 0:
            count[i] += 1
            owner[i] = lane
            i, k = K._next_claim(claims, lane, k, n_lanes, n_items)
    return count, owner


@pytest.mark.parametrize(("n_lanes", "n_items"), [(1, 7), (2, 240), (3, 10), (5, 3), (4, 0)])
def test_claims_hand_out_every_item_once(n_lanes, n_items):
    count, owner = _claim_counts(n_lanes, n_items)
    assert np.array_equal(count, np.ones(n_items, dtype=np.int64))
    assert np.all((owner >= 0) & (owner < n_lanes))


def test_claims_go_to_the_run_owner_first():
    """One lane at a time: each lane finds its own run whole, none is left to help with."""
    n_lanes, n_items = 3, 10
    claims = np.empty(n_lanes * K.CLAIM_STRIDE, dtype=np.int64)
    K._reset_claims(claims, n_lanes, n_items)
    got = []
    for lane in range(n_lanes):
        i = K._claim(claims, lane, n_lanes, n_items)
        while i >= 0:
            got.append((lane, i))
            i = K._claim(claims, lane, n_lanes, n_items)
    runs = [(v * n_items // n_lanes, (v + 1) * n_items // n_lanes) for v in range(n_lanes)]
    assert got == [(v, i) for v, (lo, hi) in enumerate(runs) for i in range(lo, hi)]


def test_candidates_match_twin(mesh):
    """Over several iterations, each colony keeps its cheapest distinct paths."""
    rng = np.random.default_rng(5)
    team = _team(mesh, 1)
    n_col, n_keep = 3, 4
    found = _found(n_col, n_keep, 40, 1)
    cand_paths, cand_lens, cand_costs = found[:3]
    kept = [[] for _ in range(n_col)]
    repeats = 0
    for _ in range(6):
        _, _, walks = _iterate(mesh, team, K.HEUR_COST_TO_GO, rng, n_col, found=found)
        walked = _as_walks(*walks[1:])
        repeats += sum(len(c) - len({tuple(p) for p, j in c if j < math.inf}) for c in walked)
        kept = naive.keep_candidates(kept, walked, n_keep)
        got = [[([int(x) for x in cand_paths[c, k, : cand_lens[c, k]]], float(cand_costs[c, k]))
                for k in range(n_keep) if np.isfinite(cand_costs[c, k])] for c in range(n_col)]
        assert got == kept
    assert repeats > 0, "no repeated path: the test did not exercise the duplicate rule"
    assert all(len(k) == n_keep for k in kept)


def _colony_state(mesh, tau_e, tau_p, n_col, n_ant, max_steps, n_keep, n_it, lanes):
    """Fresh working arrays of :func:`colony_iterations`, pheromone copied."""
    return {
        "tau_e": tau_e.copy(), "tau_p": tau_p.copy(), "total": point_total(tau_p),
        "flat": np.full((n_col, K.tile_count(mesh.nx, mesh.n_nodes)), -1.0, dtype=np.float32),
        "summed": np.zeros(K.tile_count(mesh.nx, mesh.n_nodes), dtype=np.bool_),
        "visited": np.zeros((lanes, mesh.n_nodes), dtype=np.int64),
        "paths": np.zeros((n_col, n_ant, max_steps + 1), dtype=np.int32),
        "lens": np.zeros((n_col, n_ant), dtype=np.int64),
        "costs": np.zeros((n_col, n_ant)),
        "cand_paths": np.zeros((n_col, n_keep, max_steps + 1), dtype=np.int32),
        "cand_lens": np.zeros((n_col, n_keep), dtype=np.int64),
        "cand_costs": np.full((n_col, n_keep), np.inf),
        "dead": np.zeros(n_col, dtype=np.int64),
        "convergence": np.full((n_it, n_col), np.nan),
    }


@pytest.mark.parametrize("heuristic", [K.HEUR_PAPER, K.HEUR_COST_TO_GO])
@pytest.mark.parametrize(("rule", "clamp"), [(K.RULE_BELOW_MEAN, True),
                                             (K.RULE_ITERATION_BEST, True),
                                             (K.RULE_GLOBAL_BEST, True), (K.RULE_ALL, False)])
def test_colony_iterations_match_the_twins_in_turn(mesh, heuristic, rule, clamp):
    """The fused kernel the colonies run = walk, keep candidates, update, per colony; the
    ants of an iteration may be walked in batches, on any number of lanes, and the
    iterations run in one call or one at a time."""
    rng = np.random.default_rng(21 + rule)
    team = _team(mesh, 1)
    starts, heads, targets = team[:3]
    n_col, n_ant, max_steps, n_keep, n_it = 3, 10, 40, 3, 4
    rho, q, lo, hi, alpha, beta = 0.7, 10.0, 0.1, 10.0, 3.0, 2.0
    steer = _steer(team, heuristic, alpha, beta)
    ctg, slot, eps = steer[1:4]
    tau_e, tau_p = _random_pheromone(rng, n_col, mesh.n_nodes)
    seeds = rng.integers(0, 2**64, size=n_it, dtype=np.uint64)

    def run(st, its, a0, a1):
        K.colony_iterations(
            (mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km), (starts, heads, targets, 1),
            steer, (st["tau_e"], st["tau_p"], st["total"], st["flat"], st["summed"]),
            (rho, q, lo, hi, rule, clamp),
            (st["visited"], st["paths"], st["lens"], st["costs"]),
            (st["cand_paths"], st["cand_lens"], st["cand_costs"], st["dead"],
             st["convergence"]),
            (seeds[its], its.start, a0, a1, a1 == n_ant))

    st = _colony_state(mesh, tau_e, tau_p, n_col, n_ant, max_steps, n_keep, n_it, 2)
    want_e, want_p = tau_e.copy(), tau_p.copy()
    want_dead = np.zeros(n_col, dtype=np.int64)
    kept = [[] for _ in range(n_col)]
    for it in range(n_it):
        for a0, a1 in ((0, 4), (4, n_ant)):  # an iteration's ants in two calls, as one
            run(st, slice(it, it + 1), a0, a1)
        walks = naive.walk_colonies(mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km,
                                    starts, heads, targets, heuristic, ctg, slot, eps, want_e,
                                    want_p, n_col, alpha, beta, 1, seeds[it], n_ant, max_steps)
        kept = naive.keep_candidates(kept, walks, n_keep)
        best = [k[0] if k else None for k in kept]
        want_e, want_p = naive.update_pheromone(want_e, want_p, walks, best, mesh.nx, rho, q,
                                                lo, hi, rule, clamp)
        assert _as_walks(st["paths"], st["lens"], st["costs"]) == walks
        want_dead += [sum(j == math.inf for _, j in colony) for colony in walks]
        assert st["dead"].tolist() == want_dead.tolist()
        got = [[([int(x) for x in st["cand_paths"][c, k, : st["cand_lens"][c, k]]],
                 float(st["cand_costs"][c, k]))
                for k in range(n_keep) if np.isfinite(st["cand_costs"][c, k])]
               for c in range(n_col)]
        assert got == kept
        assert st["convergence"][it].tolist() == [k[0][1] if k else math.inf for k in kept]
        assert np.array_equal(st["tau_e"], want_e)
        assert np.array_equal(st["tau_p"], want_p)
        assert np.array_equal(st["total"], point_total(want_p))  # summed for the next one
    at_once = _colony_state(mesh, tau_e, tau_p, n_col, n_ant, max_steps, n_keep, n_it, 3)
    run(at_once, slice(0, n_it), 0, n_ant)
    for name, value in st.items():
        if name != "visited":  # scratch, one row per lane
            assert np.array_equal(at_once[name], value), name


def _solve_once(colonies, mesh, rng, turn=1):
    """One iteration of three colonies from the corners of the paper mesh."""
    n = mesh.n_nodes
    starts = np.array([0, 20, 40], dtype=np.int64)
    targets = np.array([n - 1, n - 30, n - 1], dtype=np.int64)
    heads = np.full(3, -1, dtype=np.int64)
    ctg, slot = cost_to_go_tables(mesh, targets, turn)
    return colonies.solve(mesh, starts, heads, targets, turn, rng, ctg, slot)


@pytest.mark.parametrize("deposit", ["below-mean", "iteration-best", "global-best"])
def test_max_min_pheromone_stays_in_bounds(paper_mesh, deposit):
    colonies = AntColonies(ants=10, iterations=1, tau_min=0.1, tau_max=10.0, deposit=deposit)
    rng = np.random.default_rng(0)
    for _ in range(6):  # one update per solve; the pheromone is kept between solves
        _solve_once(colonies, paper_mesh, rng)
        for tau in (colonies.tau_edge_, colonies.tau_point_):
            assert tau.min() >= np.float32(0.1)
            assert tau.max() <= np.float32(10.0)
    # the bounds are reached: evaporation alone would go far below tau_min by now
    assert colonies.tau_point_.min() == np.float32(0.1)


def test_ant_system_is_not_clamped(paper_mesh):
    colonies = AntColonies(ants=20, iterations=1, tau_min=0.1, tau_max=10.0, max_min=False)
    rng = np.random.default_rng(0)
    for _ in range(6):
        _solve_once(colonies, paper_mesh, rng)
    # never-visited edges evaporate to 10 * 0.3**6, deposits pile up on the start nodes
    assert colonies.tau_edge_.min() < 0.1
    assert colonies.tau_point_.max() > 10.0


def _written(st, nx):
    """The colonies' pheromone with every flat tile written out (copies)."""
    te, tp, flat = st["tau_e"].copy(), st["tau_p"].copy(), st["flat"].copy()
    K.write_out(te, tp, flat, nx)
    return te, tp


@pytest.mark.parametrize("lanes", [1, 3, 5])
@pytest.mark.parametrize(("rule", "clamp"), [(K.RULE_BELOW_MEAN, True), (K.RULE_ALL, False)])
def test_flat_tiles_match_the_twins(lanes, rule, clamp):
    """On a mesh of several tiles, ants near one corner, pheromone new (every tile flat at
    tau_max, the arrays NaN: a read of a flat tile's array would show): the pheromone
    written out and the sums stay the twins', iteration after iteration; tiles nobody
    walks stay flat. Five lanes for three colonies: the run-wise update (every tile
    written out first)."""
    mesh = Mesh(47, 39, 1.0, [ThreatDisc(8.0, 6.0, 3.0, 2.0)])
    n = mesh.n_nodes
    starts = np.array([0, 2, 48], dtype=np.int64)
    heads = np.array([-1, -1, -1], dtype=np.int64)
    targets = np.array([10 * 48 + 9, 9 * 48 + 12, 11 * 48 + 3], dtype=np.int64)
    ctg, slot = cost_to_go_tables(mesh, targets, 1)
    team = (starts, heads, targets, ctg, slot)
    n_col, n_ant, max_steps, n_keep, n_it = 3, 6, 40, 2, 8
    rho, q, lo, hi = 0.7, 10.0, 0.1, 10.0
    steer = _steer(team, K.HEUR_COST_TO_GO, 3.0, 2.0)
    want_e = np.full((n_col, n, 8), hi, dtype=np.float32)
    want_p = np.full((n_col, n), hi, dtype=np.float32)
    st = _colony_state(mesh, np.full_like(want_e, np.nan), np.full_like(want_p, np.nan),
                       n_col, n_ant, max_steps, n_keep, n_it, lanes)
    st["flat"][:] = hi
    st["total"], st["summed"] = K.pheromone_state(st["tau_e"], st["tau_p"], mesh.nx,
                                                  st["flat"])[2::2]
    assert np.array_equal(st["total"], point_total(want_p))
    seeds = np.random.default_rng(4).integers(0, 2**64, size=n_it, dtype=np.uint64)
    kept = [[] for _ in range(n_col)]
    for it in range(n_it):
        K.colony_iterations(
            (mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km), (starts, heads, targets, 1),
            steer, (st["tau_e"], st["tau_p"], st["total"], st["flat"], st["summed"]),
            (rho, q, lo, hi, rule, clamp),
            (st["visited"], st["paths"], st["lens"], st["costs"]),
            (st["cand_paths"], st["cand_lens"], st["cand_costs"], st["dead"],
             st["convergence"]), (seeds[it:it + 1], it, 0, n_ant, True))
        walks = naive.walk_colonies(mesh.neighbor, mesh.cost, mesh.nx, mesh.spacing_km,
                                    starts, heads, targets, *steer[:4], want_e, want_p, n_col,
                                    3.0, 2.0, 1, seeds[it], n_ant, max_steps)
        assert _as_walks(st["paths"], st["lens"], st["costs"]) == walks
        kept = naive.keep_candidates(kept, walks, n_keep)
        want_e, want_p = naive.update_pheromone(want_e, want_p, walks,
                                                [k[0] if k else None for k in kept], mesh.nx,
                                                rho, q, lo, hi, rule, clamp)
        got_e, got_p = _written(st, mesh.nx)
        assert np.array_equal(got_e, want_e)
        assert np.array_equal(got_p, want_p)
        assert np.array_equal(st["total"], point_total(want_p))
    flat = st["flat"]
    if lanes > n_col:
        assert np.all(flat < 0)  # written out for the run-wise update
    else:  # the ants' corner is written out, the far tiles are flat (at tau_min if bounded)
        assert (flat < 0).any()
        far = flat[:, -1]
        assert np.all(far == np.float32(lo)) if clamp else np.all((far > 0) & (far < lo))
        assert st["summed"].any() == clamp


def _resident_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="reads /proc")
def test_pheromone_arrays_take_memory_only_where_written():
    """The colonies' pheromone is made by ``sparse_zeros``: 512 MiB of zeros, one value
    written every 4 MiB, take well under a MiB per write (in huge pages, 2 MiB each)."""
    a = sparse_zeros((2**26, 2), np.float32)
    before = _resident_mib()
    a[:: 2**19] = 1.0
    grown = _resident_mib() - before
    assert a.dtype == np.float32 and a.shape == (2**26, 2)
    assert float(a.sum()) == 2 * 2**26 / 2**19
    assert grown < 16
