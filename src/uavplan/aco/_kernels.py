"""Numba kernels of the ant colonies: the ant walk, the pheromone update and the candidates.

They take only arrays and scalars. Each has a slow, obvious twin in ``tests/naive.py``
that must agree with it exactly on the same inputs and random draws.

The conventions are the mesh's (see :mod:`uavplan._search`); a heading of -1 means "no
heading yet" (the first move is free).
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

from .. import _search as S
from ..mesh import DIRS, allowed_turn, step_dir

HEUR_PAPER = 0
HEUR_COST_TO_GO = 1

RULE_BELOW_MEAN = 0
RULE_ITERATION_BEST = 1
RULE_GLOBAL_BEST = 2
RULE_ALL = 3


@njit(cache=True, inline="always")
def _pow(x, a):
    if a == 1.0:
        return x
    if a == 2.0:
        return x * x
    if a == 3.0:
        return x * x * x
    if a == 0.0:
        return 1.0
    return x**a


# -- work sharing between the lanes of a parallel section -------------------------------------

#: int64 slots from one lane's claim counter to the next (128 bytes: no two share a line).
CLAIM_STRIDE = 16


def _is_counter(counter) -> bool:
    return isinstance(counter, types.Array) and counter.dtype == types.int64


def _cell(context, builder, signature, args):
    """The address of ``counter[index]``, the intrinsic's first two arguments."""
    ary_t = signature.args[0]
    ary = context.make_array(ary_t)(context, builder, args[0])
    return cgutils.get_item_pointer(context, builder, ary_t, ary, [args[1]])


@intrinsic
def _fetch_add(typingctx, counter, index, value):
    """``counter[index] += value`` as one atomic step (int64 array); returns the old value."""
    if not _is_counter(counter):
        return None

    def codegen(context, builder, signature, args):
        return builder.atomic_rmw("add", _cell(context, builder, signature, args), args[2],
                                  "monotonic")

    return types.int64(counter, types.intp, types.int64), codegen


@intrinsic
def _done_add(typingctx, counter, index):
    """``counter[index] += 1`` as one atomic step that publishes the lane's writes before it
    (acquire-release: the lane that sees the count also sees them)."""
    if not _is_counter(counter):
        return None

    def codegen(context, builder, signature, args):
        return builder.atomic_rmw("add", _cell(context, builder, signature, args),
                                  ir.Constant(ir.IntType(64), 1), "acq_rel")

    return types.int64(counter, types.intp), codegen


@intrinsic
def _load_acquire(typingctx, counter, index):
    """``counter[index]`` read atomically, seeing the writes published before it."""
    if not _is_counter(counter):
        return None

    def codegen(context, builder, signature, args):
        return builder.load_atomic(_cell(context, builder, signature, args), "acquire", 8)

    return types.int64(counter, types.intp), codegen


@intrinsic
def _sched_yield(typingctx):
    """The C library's ``sched_yield()``: the core goes to another runnable thread, if any."""
    sig = types.int32()

    def codegen(context, builder, signature, args):
        fn = cgutils.get_or_insert_function(builder.module,
                                            ir.FunctionType(ir.IntType(32), []), "sched_yield")
        return builder.call(fn, [])

    return sig, codegen


@njit(cache=True)
def _reset_claims(claims, n_lanes, n_items):
    """Lane ``v`` owns the run of items ``v * n_items // n_lanes`` onwards."""
    for v in range(n_lanes):
        claims[v * CLAIM_STRIDE] = v * n_items // n_lanes


@njit(cache=True, inline="always")
def _claim(claims, v, n_lanes, n_items):
    """The next unclaimed item of lane ``v``'s run, or -1 when none is left.

    Every item is claimed once. A lane claims its own run's items first and then helps the
    other lanes with theirs, so a lane whose core is slow (a busy host) is not waited for.
    """
    i = _fetch_add(claims, v * CLAIM_STRIDE, 1)
    return i if i < (v + 1) * n_items // n_lanes else -1


@njit(cache=True, inline="always")
def _next_claim(claims, lane, k, n_lanes, n_items):
    """``(item, k)``: lane ``lane``'s next item, from its own run (``k = 0``) or else from
    the ``k``-th lane after it, and the ``k`` to pass on the next call; ``(-1, n_lanes)``
    when every run is done. Start with ``k = 0``."""
    while k < n_lanes:
        i = _claim(claims, (lane + k) % n_lanes, n_lanes, n_items)
        if i >= 0:
            return i, k
        k += 1
    return -1, k


# -- random draws: SplitMix64 streams, one per (iteration seed, colony, ant) -------------------

GOLDEN = np.uint64(0x9E3779B97F4A7C15)


@njit(cache=True, inline="always")
def _mix64(z):
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@njit(cache=True, inline="always")
def ant_key(seed, c, a):
    """The stream of ant ``a`` of colony ``c`` under the iteration seed ``seed`` (uint64)."""
    return _mix64(seed ^ _mix64((np.uint64(c) << np.uint64(32)) + np.uint64(a) + GOLDEN))


@njit(cache=True, inline="always")
def uniform(key, k):
    """The ``k``-th draw in [0, 1) of stream ``key`` (53 random bits)."""
    z = _mix64(np.uint64(key) + np.uint64(k + 1) * GOLDEN)
    return np.float64(z >> np.uint64(11)) * (1.0 / 9007199254740992.0)


# -- pheromone by tiles ------------------------------------------------------------------------
#
# A colony's pheromone is kept by square tiles of TILE x TILE nodes. A tile is either
# written out (its values are in tau_e and tau_p; flat[c, t] < 0) or flat: every edge and
# point value of it equals flat[c, t] >= 0, and the arrays are neither read nor written
# there. New pheromone is flat at tau_max, so no colony pays for the mesh it never walks:
# a flat tile no ant deposits on is updated as one value (the same operations, in float32,
# as each of its values would get); a tile is written out when an ant first deposits on
# it, and flat again (at tau_min) once the Max-Min bounds have clamped every value of it
# there.

#: Nodes a side of a pheromone tile.
TILE = 16


def tile_count(nx: int, n_nodes: int) -> int:
    """Tiles of :data:`TILE` x :data:`TILE` nodes of a mesh ``nx`` nodes wide."""
    return -(-nx // TILE) * -(-(n_nodes // nx) // TILE)


@njit(cache=True, inline="always")
def _tile_xy(x, y, tiles_x):
    return (y // TILE) * tiles_x + x // TILE


@njit(cache=True, inline="always")
def _tile(u, nx, tiles_x):
    return _tile_xy(u % nx, u // nx, tiles_x)


@njit(cache=True)
def _write_tile(c, t, tau_e, tau_p, flat, nx):
    """Write flat tile ``t`` of colony ``c`` out into the arrays."""
    v = flat[c, t]
    tiles_x = (nx + TILE - 1) // TILE
    ny = tau_p.shape[1] // nx
    x0, y0 = (t % tiles_x) * TILE, (t // tiles_x) * TILE
    for y in range(y0, min(y0 + TILE, ny)):
        for u in range(y * nx + x0, y * nx + min(x0 + TILE, nx)):
            for d in range(8):
                tau_e[c, u, d] = v
            tau_p[c, u] = v
    flat[c, t] = -1.0


@njit(cache=True)
def _write_colony(c, tau_e, tau_p, flat, nx):
    for t in range(flat.shape[1]):
        if flat[c, t] >= 0:
            _write_tile(c, t, tau_e, tau_p, flat, nx)


@njit(cache=True)
def write_out(tau_e, tau_p, flat, nx):
    """Write every flat tile out: afterwards ``tau_e`` and ``tau_p`` hold every value."""
    for c in range(flat.shape[0]):
        _write_colony(c, tau_e, tau_p, flat, nx)


@njit(cache=True)
def _sum_tiles(t0, t1, tau_p, flat, point_total, summed, nx, tau_min, acc):
    """``point_total`` of tiles ``t0 .. t1 - 1``: each node's point pheromone summed over the
    colonies in float64, colony by colony from 0 (flat tiles give their value). A tile
    whose every colony is flat at ``tau_min``, and was when last summed (``summed[t]``),
    keeps its sums (the same values, the same order). ``acc``: scratch of ``TILE**2``."""
    n_col = flat.shape[0]
    tiles_x = (nx + TILE - 1) // TILE
    ny = point_total.shape[0] // nx
    for t in range(t0, t1):
        low = True
        for c in range(n_col):
            low = low and flat[c, t] == tau_min
        if low and summed[t]:
            continue
        summed[t] = low
        x0, y0 = (t % tiles_x) * TILE, (t // tiles_x) * TILE
        w = min(x0 + TILE, nx) - x0
        h = min(y0 + TILE, ny) - y0
        for j in range(w * h):  # loops, not slices: slices compile numba's array code
            acc[j] = 0.0
        for c in range(n_col):
            f = flat[c, t]
            if f >= 0:
                for j in range(w * h):
                    acc[j] += np.float64(f)
                continue
            for j in range(h):
                u = (y0 + j) * nx + x0
                for i in range(w):
                    acc[j * w + i] += np.float64(tau_p[c, u + i])
        for j in range(h):
            u = (y0 + j) * nx + x0
            for i in range(w):
                point_total[u + i] = acc[j * w + i]


@njit(cache=True)
def _sum_all(tau_p, flat, nx):
    summed = np.zeros(flat.shape[1], dtype=np.bool_)
    point_total = np.empty(tau_p.shape[1])
    _sum_tiles(np.int64(0), flat.shape[1], tau_p, flat, point_total, summed, nx,
               np.float32(np.nan), np.empty(TILE * TILE))
    return point_total, summed


def pheromone_state(tau_e, tau_p, nx: int, flat=None) -> tuple:
    """The kernels' ``pheromone`` tuple: the pheromone, its sum over colonies, which tiles
    are flat (``flat``: none by default, every value written out) and which sums were
    made with every colony flat at ``tau_min``."""
    if flat is None:
        flat = np.full((tau_p.shape[0], tile_count(nx, tau_p.shape[1])), -1.0,
                       dtype=np.float32)
    point_total, summed = _sum_all(tau_p, flat, nx)
    return tau_e, tau_p, point_total, flat, summed


# -- the colonies' arguments -------------------------------------------------------------------
#
# The kernels take their arrays and scalars in tuples, one per role:
#   graph     = (neighbor, cost, nx, spacing_km)           the mesh
#   team      = (starts, heads, targets, turn)             the query: per colony, and the turn rule
#   steer     = (heuristic, ctg, ctg_slot, eps, alpha, beta, coupled)  how an ant weighs a move
#                                                   (Eq. 11; Eq. 10 when coupled)
#   pheromone = (tau_e, tau_p, point_total, flat, summed)  edge and point pheromone, the
#                                                          point pheromone summed over colonies,
#                                                          and the flat tiles (below)
#   rules     = (rho, q, tau_min, tau_max, rule, clamp)    the update (Eqs. 12-18)
#   walks     = (visited, paths, lens, costs)              this iteration's ants
#   found     = (cand_paths, cand_lens, cand_costs, dead, convergence)  what the colonies keep
#   batch     = (seeds, it0, a0, a1, update)               which iterations and ants to run


@njit(cache=True)
def _walk_ant(c, a, graph, team, steer, pheromone, seed, seen, stamp, walks, w, opt, val):
    """Ant ``a`` of colony ``c`` walks from its colony's start (Eq. 11).

    It draws its ``k``-th move from ``uniform(ant_key(seed, c, a), k)`` in [0, 1): the first
    allowed move whose cumulative weight ``tau^alpha * eta^beta`` exceeds the draw times the
    total, so the walk does not depend on the lane that runs it. It walks at most
    ``paths.shape[2] - 1`` moves and writes ``paths[c, a]`` (nodes), ``lens[c, a]`` (nodes
    walked) and ``costs[c, a]`` (path cost, ``inf`` for a dead ant: one with no allowed
    move or out of steps). Eq. 10's coupling divides by ``point_total[u] - tau_p[c, u]``,
    the other colonies' point pheromone on ``u`` (``point_total`` is the sum over all
    colonies, taken before the iteration), when ``coupled`` (``steer[6]``) and the team has
    more than one colony. A flat tile's pheromone is read from ``flat``. ``seen`` is its
    lane's row of visit stamps, ``w``, ``opt``, ``val`` scratch arrays of 8.
    """
    neighbor, cost, nx, spacing = graph
    starts, heads, targets, turn = team
    heuristic, ctg, ctg_slot, eps, alpha, beta, coupling = steer
    tau_e, tau_p, point_total, flat = pheromone[0], pheromone[1], pheromone[2], pheromone[3]
    paths, lens, costs = walks[1], walks[2], walks[3]
    tiles_x = (nx + TILE - 1) // TILE
    n_uav = starts.shape[0]
    slot = ctg_slot[c]
    target = targets[c]
    hd = heads[c]
    max_steps = paths.shape[2] - 1
    coupled = coupling and n_uav > 1
    key = ant_key(seed, c, a)
    tx = (target % nx) * spacing
    ty = (target // nx) * spacing
    s = starts[c]
    x = s % nx
    y = s // nx
    seen[s] = stamp
    paths[c, a, 0] = s
    total_cost = 0.0
    k = 0
    alive = True
    while s != target:
        if k == max_steps:
            alive = False
            break
        m = 0
        best = np.inf
        for d in range(8):
            u = neighbor[s, d]
            if u < 0 or seen[u] == stamp or not allowed_turn(hd, d, turn):
                continue
            if heuristic == HEUR_COST_TO_GO:
                v = cost[s, d] + ctg[slot, u, d]
                if not v < np.inf:
                    continue
                val[m] = v
                if v < best:
                    best = v
            opt[m] = d
            m += 1
        if m == 0:
            alive = False
            break
        f_s = flat[c, _tile_xy(x, y, tiles_x)]
        total = 0.0
        for i in range(m):
            d = opt[i]
            u = neighbor[s, d]
            if heuristic == HEUR_COST_TO_GO:
                eta = 1.0 / (val[i] - best + eps)
            else:
                dist = np.hypot((u % nx) * spacing - tx, (u // nx) * spacing - ty)
                eta = 1.0 / (max(cost[s, d], 1e-12) * max(dist, 0.5 * spacing))
            tau = np.float64(f_s if f_s >= 0 else tau_e[c, s, d])
            if coupled:
                f_u = flat[c, _tile_xy(x + DIRS[d, 0], y + DIRS[d, 1], tiles_x)]
                other = point_total[u] - np.float64(f_u if f_u >= 0 else tau_p[c, u])
                tau = tau * (n_uav - 1) / max(other, 1e-30)
            total += _pow(tau, alpha) * _pow(eta, beta)
            w[i] = total
        r = uniform(key, k) * total
        pick = m - 1
        for i in range(m):
            if w[i] > r:
                pick = i
                break
        d = opt[pick]
        u = neighbor[s, d]
        total_cost += cost[s, d]
        k += 1
        paths[c, a, k] = u
        seen[u] = stamp
        s = u
        x += DIRS[d, 0]
        y += DIRS[d, 1]
        hd = d
    lens[c, a] = k + 1
    costs[c, a] = total_cost if alive else np.inf


@njit(cache=True)
def _amounts_of(c, costs, cand_costs, q, rule, out):
    """``Q / J_k`` of every ant of colony ``c`` that deposits this iteration, 0 for one that
    does not: ``out[c, a]`` for ant ``a``, ``out[c, n_ants]`` for the colony's best
    candidate (the global-best rule). See :func:`update_pheromone`."""
    n_ant = costs.shape[1]
    for a in range(n_ant + 1):
        out[c, a] = 0.0
    if rule == RULE_GLOBAL_BEST:
        if cand_costs[c, 0] < np.inf:
            out[c, n_ant] = q / max(cand_costs[c, 0], 1e-12)
        return
    n_alive = 0
    mean = 0.0
    best = np.inf
    best_a = -1
    for a in range(n_ant):
        if costs[c, a] < np.inf:
            n_alive += 1
            mean += costs[c, a]
            if costs[c, a] < best:
                best = costs[c, a]
                best_a = a
    if n_alive == 0:
        return
    mean /= n_alive
    for a in range(n_ant):
        j = costs[c, a]
        if not j < np.inf:
            continue
        if rule == RULE_ITERATION_BEST and a != best_a:
            continue
        if rule == RULE_BELOW_MEAN and j > mean:
            continue
        out[c, a] = q / max(j, 1e-12)


@njit(cache=True)
def _deposit(c, lo, hi, te, tp, paths, lens, amounts, cand_paths, cand_lens, nx):
    """Colony ``c``'s deposits (the ``amounts`` of :func:`_amounts_of`: each ant's,
    then its best candidate's) on its nodes ``lo .. hi - 1``, whose pheromone ``tp`` and
    edge pheromone ``te`` (8 per node) start at node ``lo``."""
    n_ant = paths.shape[1]
    for a in range(n_ant + 1):
        if amounts[c, a] == 0.0:
            continue
        amt = np.float32(amounts[c, a])
        path = paths[c, a] if a < n_ant else cand_paths[c, 0]
        n = lens[c, a] if a < n_ant else cand_lens[c, 0]
        for k in range(n):
            u = path[k]
            if lo <= u < hi:
                tp[u - lo] += amt
                if k + 1 < n:
                    te[8 * (u - lo) + step_dir(u, path[k + 1], nx)] += amt


@njit(cache=True)
def _update_run(s, e, tau_e, tau_p, paths, lens, amounts, cand_paths, cand_lens, nx, keep,
                tau_min, tau_max, clamp):
    """The pheromone update of (colony, node) pairs ``s .. e - 1``, colony by colony
    (pair ``c * n_nodes + u``): evaporate, deposit the ``amounts`` of
    :func:`_amounts_of`, clamp. Each value gets the same operations in the same order
    as when a whole colony is updated at once."""
    n_nodes = tau_p.shape[1]
    tmin = np.float32(tau_min)
    tmax = np.float32(tau_max)
    for c in range(s // n_nodes, (e + n_nodes - 1) // n_nodes):
        lo = max(s - c * n_nodes, 0)
        hi = min(e - c * n_nodes, n_nodes)
        te = tau_e[c].reshape(-1)[8 * lo:8 * hi]
        tp = tau_p[c, lo:hi]
        te *= keep
        tp *= keep
        _deposit(c, lo, hi, te, tp, paths, lens, amounts, cand_paths, cand_lens, nx)
        if clamp:
            for i in range(te.shape[0]):
                te[i] = min(max(te[i], tmin), tmax)
            for i in range(tp.shape[0]):
                tp[i] = min(max(tp[i], tmin), tmax)


@njit(cache=True)
def _update_colony(c, tau_e, tau_p, paths, lens, amounts, cand_paths, cand_lens, nx, keep,
                   tau_min, tau_max, clamp, flat):
    """:func:`_update_run` of one whole colony, tile by tile: a flat tile no ant deposits on
    gets the update as its one value; one an ant deposits on is written out first; a
    written tile that the Max-Min bounds clamp to ``tau_min`` throughout turns flat. Every
    value gets the same operations in the same order as when written out."""
    n_nodes = tau_p.shape[1]
    n_ant = paths.shape[1]
    tiles_x = (nx + TILE - 1) // TILE
    ny = n_nodes // nx
    n_tiles = flat.shape[1]
    tmin = np.float32(tau_min)
    tmax = np.float32(tau_max)
    touched = np.zeros(n_tiles, dtype=np.bool_)
    for a in range(n_ant + 1):
        if amounts[c, a] == 0.0:
            continue
        path = paths[c, a] if a < n_ant else cand_paths[c, 0]
        n = lens[c, a] if a < n_ant else cand_lens[c, 0]
        for k in range(n):
            touched[_tile(path[k], nx, tiles_x)] = True
    te = tau_e[c].reshape(-1)
    tp = tau_p[c]
    for t in range(n_tiles):
        if flat[c, t] >= 0:
            if not touched[t]:
                v = flat[c, t] * keep
                flat[c, t] = min(max(v, tmin), tmax) if clamp else v
                continue
            _write_tile(c, t, tau_e, tau_p, flat, nx)
        x0, y0 = (t % tiles_x) * TILE, (t // tiles_x) * TILE
        for y in range(y0, min(y0 + TILE, ny)):
            for u in range(y * nx + x0, y * nx + min(x0 + TILE, nx)):
                for d in range(8):
                    te[8 * u + d] *= keep
                tp[u] *= keep
    _deposit(c, np.int64(0), n_nodes, te, tp, paths, lens, amounts, cand_paths, cand_lens, nx)
    if not clamp:
        return
    for t in range(n_tiles):
        if flat[c, t] >= 0:
            continue
        low = True
        x0, y0 = (t % tiles_x) * TILE, (t // tiles_x) * TILE
        for y in range(y0, min(y0 + TILE, ny)):
            for u in range(y * nx + x0, y * nx + min(x0 + TILE, nx)):
                for d in range(8):
                    v = min(max(te[8 * u + d], tmin), tmax)
                    te[8 * u + d] = v
                    low = low and v == tmin
                v = min(max(tp[u], tmin), tmax)
                tp[u] = v
                low = low and v == tmin
        if low:
            flat[c, t] = tmin


@njit(cache=True)
def _colony_update(c, pheromone, rules, walks, found, amounts, nx):
    """Colony ``c``'s deposit amounts (:func:`_amounts_of`, into ``amounts``) and, with at
    least as many colonies as lanes (``walks[0].shape[0]``), its update by tiles
    (:func:`_update_colony`); with fewer, its tiles written out for the run-wise update
    (:func:`_run_update`: a run may split a tile)."""
    tau_e, tau_p, flat = pheromone[0], pheromone[1], pheromone[3]
    rho, q, tau_min, tau_max, rule, clamp = rules
    paths, lens, costs = walks[1], walks[2], walks[3]
    cand_paths, cand_lens, cand_costs = found[0], found[1], found[2]
    _amounts_of(c, costs, cand_costs, q, rule, amounts)
    if tau_p.shape[0] >= walks[0].shape[0]:
        _update_colony(c, tau_e, tau_p, paths, lens, amounts, cand_paths, cand_lens, nx,
                       np.float32(1.0 - rho), tau_min, tau_max, clamp, flat)
    else:
        _write_colony(c, tau_e, tau_p, flat, nx)


@njit(cache=True)
def _run_update(b, pheromone, rules, walks, found, amounts, nx):
    """Block ``b`` of the run-wise update, for fewer colonies than lanes: the (colony,
    node) pairs in ``max(colonies, lanes)`` runs (:func:`_update_run`)."""
    tau_e, tau_p = pheromone[0], pheromone[1]
    rho, tau_min, tau_max, clamp = rules[0], rules[2], rules[3], rules[5]
    n_blocks = max(tau_p.shape[0], walks[0].shape[0])
    pairs = tau_p.shape[0] * tau_p.shape[1]
    _update_run(b * pairs // n_blocks, (b + 1) * pairs // n_blocks, tau_e, tau_p, walks[1],
                walks[2], amounts, found[0], found[1], nx, np.float32(1.0 - rho), tau_min,
                tau_max, clamp)


@njit(cache=True)
def update_pheromone(pheromone, rules, walks, found, nx):
    """Evaporate, deposit ``Q / J_k`` on edges and nodes (Eqs. 12-17), clamp (Eq. 18).

    ``rule``: below-mean (the paper's rule 1: every living ant whose cost is at most its
    colony's mean), iteration-best, global-best (the colony's best candidate so far) or
    all ants (Ant System). Dead ants never deposit. ``clamp`` applies the Max-Min bounds.
    On one thread, the pieces :func:`colony_iterations`'s lanes (``visited.shape[0]``)
    share: each colony's :func:`_colony_update`, then, with fewer colonies than lanes, the
    blocks of :func:`_run_update` (a block that splits a colony goes through its deposits
    again). The result does not depend on the lanes. ``point_total`` is not summed again
    here (see :func:`_sum_tiles`).
    """
    tau_p = pheromone[1]
    n_col, n_lanes = tau_p.shape[0], walks[0].shape[0]
    amounts = np.zeros((n_col, walks[3].shape[1] + 1))
    for c in range(n_col):
        _colony_update(c, pheromone, rules, walks, found, amounts, nx)
    if n_col < n_lanes:
        for b in range(max(n_col, n_lanes)):
            _run_update(b, pheromone, rules, walks, found, amounts, nx)


@njit(cache=True)
def _keep_one(c, paths, lens, costs, cand_paths, cand_lens, cand_costs, a0, a1):
    """Merge ants ``a0 .. a1 - 1`` of colony ``c`` into its cheapest distinct paths.

    Candidates stay sorted by cost; an ant's path enters when it is cheaper than the
    worst kept one and not already kept; equal costs keep their arrival order.
    """
    n_keep = cand_costs.shape[1]
    for a in range(a0, a1):
        j = costs[c, a]
        if not j < cand_costs[c, n_keep - 1]:
            continue
        n = lens[c, a]
        dup = False
        for k in range(n_keep):
            if cand_lens[c, k] == n and cand_costs[c, k] == j:
                same = True
                for i in range(n):
                    if cand_paths[c, k, i] != paths[c, a, i]:
                        same = False
                        break
                if same:
                    dup = True
                    break
        if dup:
            continue
        pos = n_keep - 1
        while pos > 0 and cand_costs[c, pos - 1] > j:
            cand_costs[c, pos] = cand_costs[c, pos - 1]
            cand_lens[c, pos] = cand_lens[c, pos - 1]
            # element by element: a slice assignment compiles numba's shape checks
            for i in range(cand_lens[c, pos]):
                cand_paths[c, pos, i] = cand_paths[c, pos - 1, i]
            pos -= 1
        cand_costs[c, pos] = j
        cand_lens[c, pos] = n
        for i in range(n):
            cand_paths[c, pos, i] = paths[c, a, i]


#: Phases of an iteration: the walks, the candidates kept (and, with at least as many
#: colonies as lanes, each colony's update), the run-wise update, the sums.
PHASES = 4
#: Polls a lane makes of a phase's count of finished items before it yields its core at
#: every poll (to other work on the machine, if any; else the poll goes on at once).
SPIN_POLLS = 64


@njit(cache=True)
def _phases(n_it, n_col, per, n_tiles, n_lanes, update):
    """The work of ``n_it`` iterations in phases (:data:`PHASES` an iteration): each
    phase's items, its claim counters (:func:`_reset_claims`) and its count of finished
    items, one cache line each."""
    n_p = n_it * PHASES
    items = np.zeros(n_p, dtype=np.int64)
    claims = np.empty((n_p, n_lanes * CLAIM_STRIDE), dtype=np.int64)
    done = np.zeros(n_p * CLAIM_STRIDE, dtype=np.int64)
    for i in range(n_it):
        p = i * PHASES
        items[p] = n_col * per
        items[p + 1] = n_col
        if update:
            items[p + 2] = max(n_col, n_lanes) if n_col < n_lanes else 0
            items[p + 3] = n_tiles
        for k in range(PHASES):
            _reset_claims(claims[p + k], n_lanes, items[p + k])
    return items, claims, done


@njit(cache=True)
def _finished(done, p, items):
    """Wait until every item of phase ``p`` is finished (whoever claimed it): a lane never
    waits for another lane to arrive, only for the items claimed to be done, so a lane
    that a busy core holds back is not waited for unless it holds an item."""
    polls = 0
    while _load_acquire(done, p * CLAIM_STRIDE) < items[p]:
        polls += 1
        if polls > SPIN_POLLS:
            _sched_yield()


@njit(cache=True, nogil=True)
def _lane(lane, graph, team, steer, pheromone, rules, walks, found, batch, amounts, sync):
    """Lane ``lane``'s share of :func:`colony_iterations`: phase after phase, it claims
    items (its own run first, then the others', :func:`_next_claim`), does them, counts
    each done, and waits for the phase to be finished before the next."""
    items, claims, done = sync
    tau_p, point_total, flat, summed = pheromone[1], pheromone[2], pheromone[3], pheromone[4]
    visited, paths, lens, costs = walks
    cand_paths, cand_lens, cand_costs, dead, convergence = found
    seeds, it0, a0, a1, update = batch
    nx = graph[2]
    n_col, n_ant = costs.shape
    n_lanes = visited.shape[0]
    per = a1 - a0
    tmin = np.float32(rules[2])
    w = np.empty(8)
    opt = np.empty(8, dtype=np.int64)
    val = np.empty(8)
    acc = np.empty(TILE * TILE)
    for i in range(seeds.shape[0]):
        it = it0 + i
        p = i * PHASES
        # the walks of ants a0 .. a1 - 1 of every colony
        j, k = _next_claim(claims[p], lane, 0, n_lanes, items[p])
        while j >= 0:
            c = j // per
            a = a0 + j % per
            _walk_ant(c, a, graph, team, steer, pheromone, seeds[i], visited[lane],
                      it * n_col * n_ant + c * n_ant + a + 1, walks, w, opt, val)
            _done_add(done, p * CLAIM_STRIDE)
            j, k = _next_claim(claims[p], lane, k, n_lanes, items[p])
        _finished(done, p, items)
        # each colony's candidates, dead ants and convergence; its deposits and update
        p += 1
        j, k = _next_claim(claims[p], lane, 0, n_lanes, items[p])
        while j >= 0:
            _keep_one(j, paths, lens, costs, cand_paths, cand_lens, cand_costs, a0, a1)
            for a in range(a0, a1):
                if not costs[j, a] < np.inf:
                    dead[j] += 1
            convergence[it, j] = cand_costs[j, 0]
            if update:
                _colony_update(j, pheromone, rules, walks, found, amounts, nx)
            _done_add(done, p * CLAIM_STRIDE)
            j, k = _next_claim(claims[p], lane, k, n_lanes, items[p])
        _finished(done, p, items)
        if not update:
            continue
        # fewer colonies than lanes: the update in runs of (colony, node) pairs
        p += 1
        j, k = _next_claim(claims[p], lane, 0, n_lanes, items[p])
        while j >= 0:
            _run_update(j, pheromone, rules, walks, found, amounts, nx)
            _done_add(done, p * CLAIM_STRIDE)
            j, k = _next_claim(claims[p], lane, k, n_lanes, items[p])
        _finished(done, p, items)
        # the point pheromone summed over colonies again, tile by tile
        p += 1
        j, k = _next_claim(claims[p], lane, 0, n_lanes, items[p])
        while j >= 0:
            _sum_tiles(j, j + 1, tau_p, flat, point_total, summed, nx, tmin, acc)
            _done_add(done, p * CLAIM_STRIDE)
            j, k = _next_claim(claims[p], lane, k, n_lanes, items[p])
        _finished(done, p, items)


def colony_iterations(graph, team, steer, pheromone, rules, walks, found, batch) -> None:
    """Iterations ``it0 .. it0 + len(seeds) - 1`` of the colonies, iteration ``it0 + i``
    drawing from ``seeds[i]`` (the tuples are described at the top of this section).

    For ants ``a0 .. a1 - 1`` of every colony: the walks (:func:`_walk_ant`), then each
    colony's candidates merged (:func:`_keep_one`), its dead ants added to ``dead`` and its
    cheapest candidate cost written to ``convergence[it0 + i]``; and, with ``update``, the
    pheromone update over all ants (:func:`update_pheromone`'s), with ``point_total``
    summed again for the next iteration (:func:`_sum_tiles`). Iteration ``it`` stamps its
    visits from ``it * n_colonies * n_ants``.

    The lanes (``visited.shape[0]``) run at once, on threads
    (:func:`uavplan._search.on_lanes`), each going through the phases of every iteration
    (:func:`_lane`) and sharing each phase's items with the others; a phase starts when
    the one before is finished. So the threads are woken once a call, not at every phase
    (a crowded solve had about 60 numba parallel sections of 0.2 ms: a sleeping thread's
    wake-up took a good part of each), and no thread spins while it waits for work. The
    walks read the pheromone of the previous iteration only, so the ants run
    independently. Walking an iteration's ants in several calls (``update`` on the last)
    gives the same result as one call, and so does running the iterations one call at a
    time; the caller may stop between calls.
    """
    visited, costs, flat = walks[0], walks[3], pheromone[3]
    seeds, a0, a1, update = batch[0], batch[2], batch[3], batch[4]
    n_col, n_ant = costs.shape
    n_lanes = visited.shape[0]
    sync = _phases(seeds.shape[0], n_col, a1 - a0, flat.shape[1], n_lanes, update)
    amounts = np.zeros((n_col, n_ant + 1))
    S.on_lanes(lambda lane: _lane(lane, graph, team, steer, pheromone, rules, walks, found,
                                  batch, amounts, sync), n_lanes)
