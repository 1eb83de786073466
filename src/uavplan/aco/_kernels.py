"""Numba kernels of the planners: ant walk, pheromone update, candidates, reverse Dijkstra.

They take only arrays and scalars. Each has a slow, obvious twin in ``tests/naive.py``
that must agree with it exactly on the same inputs and random draws.

Conventions: node ``n`` has mesh coordinates ``(n % nx, n // nx)``; direction ``d`` is
one of 8 headings counter-clockwise from east; ``neighbor[n, d]`` is -1 off the mesh;
``cost[n, d]`` is ``inf`` where there is no edge. A heading of -1 means "no heading yet"
(the first move is free). ``turn`` is the largest heading change in 45-degree steps.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange, types
from numba.core import cgutils
from numba.extending import intrinsic

HEUR_PAPER = 0
HEUR_COST_TO_GO = 1

RULE_BELOW_MEAN = 0
RULE_ITERATION_BEST = 1
RULE_GLOBAL_BEST = 2
RULE_ALL = 3

# direction of a step (dx, dy), indexed by (dy + 1) * 3 + (dx + 1); 8 marks "no step"
DIR_OF = np.array([5, 6, 7, 4, 8, 0, 3, 2, 1], dtype=np.int64)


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


@njit(cache=True, inline="always")
def _turn_ok(d_from, d_to, turn):
    if d_from < 0:
        return True
    diff = (d_to - d_from) % 8
    return min(diff, 8 - diff) <= turn


@njit(cache=True, inline="always")
def _step_dir(a, b, nx):
    dx = b % nx - a % nx
    dy = b // nx - a // nx
    return DIR_OF[(dy + 1) * 3 + dx + 1]


# -- work sharing between the lanes of a parallel section -------------------------------------

#: int64 slots from one lane's claim counter to the next (128 bytes: no two share a line).
CLAIM_STRIDE = 16


@intrinsic
def _fetch_add(typingctx, counter, index, value):
    """``counter[index] += value`` as one atomic step (int64 array); returns the old value."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64):
        return None
    sig = types.int64(counter, types.intp, types.int64)

    def codegen(context, builder, signature, args):
        ary_t = signature.args[0]
        ary = context.make_array(ary_t)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, ary_t, ary, [args[1]])
        return builder.atomic_rmw("add", ptr, args[2], "monotonic")

    return sig, codegen


@njit(cache=True)
def _new_claims(n_lanes):
    """Claim counters of ``n_lanes`` lanes, one per cache line (see :func:`_claim`)."""
    return np.empty(n_lanes * CLAIM_STRIDE, dtype=np.int64)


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


@njit(cache=True)
def _walk_ant(c, a, neighbor, cost, nx, spacing, start, hd, target, heuristic, ctg, slot, eps,
              tau_e, tau_p, point_total, n_uav, alpha, beta, turn, seed, seen, stamp, paths,
              lens, costs, w, opt, val):
    """Ant ``a`` of colony ``c`` (see :func:`walk_colonies`); ``seen`` is its lane's row of
    visit stamps, ``w``, ``opt``, ``val`` scratch arrays of 8."""
    max_steps = paths.shape[2] - 1
    coupled = n_uav > 1
    key = ant_key(seed, c, a)
    tx = (target % nx) * spacing
    ty = (target // nx) * spacing
    s = start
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
            if u < 0 or seen[u] == stamp or not _turn_ok(hd, d, turn):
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
        total = 0.0
        for i in range(m):
            d = opt[i]
            u = neighbor[s, d]
            if heuristic == HEUR_COST_TO_GO:
                eta = 1.0 / (val[i] - best + eps)
            else:
                dist = np.hypot((u % nx) * spacing - tx, (u // nx) * spacing - ty)
                eta = 1.0 / (max(cost[s, d], 1e-12) * max(dist, 0.5 * spacing))
            tau = np.float64(tau_e[c, s, d])
            if coupled:
                other = point_total[u] - np.float64(tau_p[c, u])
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
        hd = d
    lens[c, a] = k + 1
    costs[c, a] = total_cost if alive else np.inf


@njit(cache=True)
def _walk_lane(lane, neighbor, cost, nx, spacing, starts, heads, targets, heuristic, ctg,
               ctg_slot, eps, tau_e, tau_p, point_total, n_uav, alpha, beta, turn, seed,
               visited, stamp0, paths, lens, costs, a0, a1, claims):
    """Lane ``lane``'s walks among ants ``a0 .. a1 - 1`` of every colony: the (colony, ant)
    pairs are split into one contiguous run per lane, so that a lane reads the pheromone of
    few colonies and its share of it stays in its core's cache; a lane done with its run
    walks the ants still left in the others' (see :func:`_next_claim`)."""
    n_lanes = visited.shape[0]
    n_ant = paths.shape[1]
    per = a1 - a0
    w = np.empty(8)
    opt = np.empty(8, dtype=np.int64)
    val = np.empty(8)
    n_all = paths.shape[0] * per
    i, k = _next_claim(claims, lane, 0, n_lanes, n_all)
    while i >= 0:
        c = i // per
        a = a0 + i % per
        _walk_ant(c, a, neighbor, cost, nx, spacing, starts[c], heads[c], targets[c],
                  heuristic, ctg, ctg_slot[c], eps, tau_e, tau_p, point_total, n_uav, alpha,
                  beta, turn, seed, visited[lane], stamp0 + c * n_ant + a + 1, paths, lens,
                  costs, w, opt, val)
        i, k = _next_claim(claims, lane, k, n_lanes, n_all)


@njit(cache=True, parallel=True)
def walk_colonies(neighbor, cost, nx, spacing, starts, heads, targets, heuristic, ctg,
                  ctg_slot, eps, tau_e, tau_p, point_total, n_uav, alpha, beta, turn, seed,
                  visited, stamp0, paths, lens, costs):
    """One iteration of every colony's ants (Eq. 11), spread over ``visited.shape[0]`` lanes.

    Ant ``a`` of colony ``c`` draws its ``k``-th move from ``uniform(ant_key(seed, c, a),
    k)`` in [0, 1): the first allowed move whose cumulative weight ``tau^alpha * eta^beta``
    exceeds the draw times the total, so the walks do not depend on the lanes. An ant walks
    at most ``paths.shape[2] - 1`` moves. Writes ``paths[c, a]`` (nodes), ``lens[c, a]``
    (nodes walked) and ``costs[c, a]`` (path cost, ``inf`` for a dead ant: one with no
    allowed move or out of steps). ``visited[lane]`` holds the visit stamps of the lane's
    ants; ant ``a`` of colony ``c`` uses ``stamp0 + c * n_ants + a + 1``, so ``stamp0``
    must grow by ``n_colonies * n_ants`` per call. Eq. 10's coupling divides by
    ``point_total[u] - tau_p[c, u]``, the other colonies' point pheromone on ``u``
    (``point_total`` is the sum over all colonies, taken before the iteration).
    """
    n_lanes = visited.shape[0]
    claims = _new_claims(n_lanes)
    _reset_claims(claims, n_lanes, paths.shape[0] * paths.shape[1])
    for lane in prange(n_lanes):
        _walk_lane(lane, neighbor, cost, nx, spacing, starts, heads, targets, heuristic, ctg,
                   ctg_slot, eps, tau_e, tau_p, point_total, n_uav, alpha, beta, turn, seed,
                   visited, stamp0, paths, lens, costs, 0, paths.shape[1], claims)


@njit(cache=True)
def _deposit_amounts(costs, cand_costs, q, rule):
    """``Q / J_k`` of every ant that deposits this iteration, 0 for one that does not:
    ``out[c, a]`` for ant ``a`` of colony ``c``, ``out[c, n_ants]`` for the colony's best
    candidate (the global-best rule). See :func:`update_pheromone`."""
    n_col, n_ant = costs.shape
    out = np.zeros((n_col, n_ant + 1))
    for c in range(n_col):
        if rule == RULE_GLOBAL_BEST:
            if cand_costs[c, 0] < np.inf:
                out[c, n_ant] = q / max(cand_costs[c, 0], 1e-12)
            continue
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
            continue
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
    return out


@njit(cache=True)
def _update_run(s, e, tau_e, tau_p, paths, lens, amounts, cand_paths, cand_lens, nx, keep,
                tau_min, tau_max, clamp):
    """The pheromone update of (colony, node) pairs ``s .. e - 1``, colony by colony
    (pair ``c * n_nodes + u``): evaporate, deposit the ``amounts`` of
    :func:`_deposit_amounts`, clamp. Each value gets the same operations in the same order
    as when a whole colony is updated at once."""
    n_nodes = tau_p.shape[1]
    n_ant = paths.shape[1]
    tmin = np.float32(tau_min)
    tmax = np.float32(tau_max)
    for c in range(s // n_nodes, (e + n_nodes - 1) // n_nodes):
        lo = max(s - c * n_nodes, 0)
        hi = min(e - c * n_nodes, n_nodes)
        te = tau_e[c].reshape(-1)[8 * lo:8 * hi]
        tp = tau_p[c, lo:hi]
        te *= keep
        tp *= keep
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
                        te[8 * (u - lo) + _step_dir(u, path[k + 1], nx)] += amt
        if clamp:
            for i in range(te.shape[0]):
                te[i] = min(max(te[i], tmin), tmax)
            for i in range(tp.shape[0]):
                tp[i] = min(max(tp[i], tmin), tmax)


@njit(cache=True, parallel=True)
def update_pheromone(tau_e, tau_p, paths, lens, costs, cand_paths, cand_lens, cand_costs, nx,
                     rho, q, tau_min, tau_max, rule, clamp, n_lanes):
    """Evaporate, deposit ``Q / J_k`` on edges and nodes (Eqs. 12-17), clamp (Eq. 18).

    ``rule``: below-mean (the paper's rule 1: every living ant whose cost is at most its
    colony's mean), iteration-best, global-best (the colony's best candidate so far) or
    all ants (Ant System). Dead ants never deposit. ``clamp`` applies the Max-Min bounds.
    The (colony, node) pairs are split into ``n_lanes`` runs updated in parallel, as
    :func:`walk_colonies` splits the (colony, ant) pairs, so that a lane updates the
    pheromone it has just read. A run is updated block by block, a block one colony (or,
    with fewer colonies than lanes, a piece of one: a block that splits a colony goes
    through its deposits again), and a lane done with its run takes the blocks left in the
    others'. The result depends neither on ``n_lanes`` nor on which lane updates a block.
    """
    amounts = _deposit_amounts(costs, cand_costs, q, rule)
    keep = np.float32(1.0 - rho)
    pairs = tau_p.shape[0] * tau_p.shape[1]
    n_blocks = max(tau_p.shape[0], n_lanes)
    claims = _new_claims(n_lanes)
    _reset_claims(claims, n_lanes, n_blocks)
    for lane in prange(n_lanes):
        b, k = _next_claim(claims, lane, 0, n_lanes, n_blocks)
        while b >= 0:
            _update_run(b * pairs // n_blocks, (b + 1) * pairs // n_blocks, tau_e, tau_p,
                        paths, lens, amounts, cand_paths, cand_lens, nx, keep, tau_min,
                        tau_max, clamp)
            b, k = _next_claim(claims, lane, k, n_lanes, n_blocks)


@njit(cache=True)
def _keep_one(c, paths, lens, costs, cand_paths, cand_lens, cand_costs, a0, a1):
    """Colony ``c``'s candidate merge of ants ``a0 .. a1 - 1`` (see :func:`keep_candidates`)."""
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
            cand_paths[c, pos] = cand_paths[c, pos - 1]
            pos -= 1
        cand_costs[c, pos] = j
        cand_lens[c, pos] = n
        cand_paths[c, pos, :n] = paths[c, a, :n]


@njit(cache=True, parallel=True)
def keep_candidates(paths, lens, costs, cand_paths, cand_lens, cand_costs):
    """Merge this iteration's living ants into each colony's cheapest distinct paths.

    Candidates stay sorted by cost; an ant's path enters when it is cheaper than the
    worst kept one and not already kept; equal costs keep their arrival order.
    """
    for c in prange(costs.shape[0]):
        _keep_one(c, paths, lens, costs, cand_paths, cand_lens, cand_costs, 0, costs.shape[1])


@njit(cache=True, parallel=True)
def fill(tau_e, tau_p, value):
    """Set every pheromone to ``value``, colonies in parallel (so are the first touches of
    freshly allocated pages)."""
    v = np.float32(value)
    for c in prange(tau_e.shape[0]):
        tau_e[c] = v
        tau_p[c] = v


@njit(cache=True, parallel=True)
def colony_iterations(neighbor, cost, nx, spacing, starts, heads, targets, heuristic, ctg,
                      ctg_slot, eps, tau_e, tau_p, point_total, n_uav, alpha, beta, turn, seeds,
                      it0, visited, paths, lens, costs, cand_paths, cand_lens, cand_costs,
                      dead, convergence, rho, q, tau_min, tau_max, rule, clamp, a0, a1,
                      update):
    """Iterations ``it0 .. it0 + len(seeds) - 1`` of the colonies, iteration ``it0 + i``
    drawing from ``seeds[i]``: :func:`walk_colonies` and :func:`keep_candidates` for ants
    ``a0 .. a1 - 1``, each colony's dead ants added to ``dead`` and its cheapest candidate
    cost written to ``convergence[it0 + i]``, and, with ``update``,
    :func:`update_pheromone` over all ants with ``point_total`` summed again for the next
    iteration. Iteration ``it`` stamps its visits from ``it * n_colonies * n_ants``.

    Three parallel sections per iteration, each over the lanes (``visited.shape[0]``):
    the walks, the update (see :func:`update_pheromone`) and the sum; the candidates are
    kept between the first two, serially. The walks read the pheromone of the previous
    iteration only, so the ants run independently. Walking an iteration's ants in several
    calls (``update`` on the last) gives the same result as one call, and so does running
    the iterations one call at a time; the caller may stop between calls.
    """
    n_col, n_ant = costs.shape
    n = tau_p.shape[1]
    n_lanes = visited.shape[0]
    claims = _new_claims(n_lanes)
    for i in range(seeds.shape[0]):
        it = it0 + i
        _reset_claims(claims, n_lanes, n_col * (a1 - a0))
        for lane in prange(n_lanes):
            _walk_lane(lane, neighbor, cost, nx, spacing, starts, heads, targets, heuristic,
                       ctg, ctg_slot, eps, tau_e, tau_p, point_total, n_uav, alpha, beta, turn,
                       seeds[i], visited, it * n_col * n_ant, paths, lens, costs, a0, a1,
                       claims)
        for c in range(n_col):
            _keep_one(c, paths, lens, costs, cand_paths, cand_lens, cand_costs, a0, a1)
            for a in range(a0, a1):
                if not costs[c, a] < np.inf:
                    dead[c] += 1
            convergence[it, c] = cand_costs[c, 0]
        if update:
            update_pheromone(tau_e, tau_p, paths, lens, costs, cand_paths, cand_lens,
                             cand_costs, nx, rho, q, tau_min, tau_max, rule, clamp, n_lanes)
            for lane in prange(n_lanes):
                lo, hi = lane * n // n_lanes, (lane + 1) * n // n_lanes
                point_total[lo:hi] = 0.0
                for c in range(n_col):
                    for u in range(lo, hi):
                        point_total[u] += np.float64(tau_p[c, u])


# -- exact search on (node, heading) states ----------------------------------------------------


@njit(cache=True)
def _heap_push(keys, items, size, key, item):
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if keys[p] < key or (keys[p] == key and items[p] <= item):
            break
        keys[i] = keys[p]
        items[i] = items[p]
        i = p
    keys[i] = key
    items[i] = item
    return size + 1


@njit(cache=True)
def _heap_pop(keys, items, size):
    """Remove the smallest (key, item) into slot ``size - 1``; return the new size."""
    size -= 1
    key = keys[size]
    item = items[size]
    top_key = keys[0]
    top_item = items[0]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        k1, k0 = keys[c + 1], keys[c]
        if c + 1 < size and (k1 < k0 or (k1 == k0 and items[c + 1] < items[c])):
            c += 1
        if key < keys[c] or (key == keys[c] and item <= items[c]):
            break
        keys[i] = keys[c]
        items[i] = items[c]
        i = c
    keys[i] = key
    items[i] = item
    keys[size] = top_key
    items[size] = top_item
    return size


@njit(cache=True)
def _reverse_search(neighbor, cost, nx, spacing, fuel_weight, start, head, target, turn,
                    blocked):
    """Reverse Dijkstra (``start < 0``) or A* towards ``start`` over (node, heading) states.

    The queue holds moves rather than states: ``E(w, b) = cost[w, b] + ctg[w + b, b]``.
    The first move popped among those a heading ``a`` allows fixes ``ctg[w, a]`` (and
    ``via[w, a] = b``), which in turn queues the one move into ``w`` with heading ``a``;
    so every move is queued once. With a start, moves are ordered by their value plus
    ``fuel_weight`` times the octile distance to it (a lower bound: every edge costs at
    least its fuel part), the start's own states are never settled (no path passes back
    through it), and the search stops at the first move out of ``start`` that ``head``
    allows, which it returns (-1 when there is none).
    """
    n = neighbor.shape[0]
    sx = start % nx
    sy = start // nx
    weight = fuel_weight * spacing if start >= 0 else 0.0
    root2 = np.sqrt(2.0) - 1.0
    ctg = np.full((n, 8), np.inf)
    via = np.full((n, 8), -1, dtype=np.int8)
    value = np.empty((n, 8))
    cap = 8 * n + 8
    keys = np.empty(cap)
    items = np.empty(cap, dtype=np.int64)
    size = 0
    for a in range(8):
        ctg[target, a] = 0.0
    for a in range(8):
        x = neighbor[target, (a + 4) % 8]
        if x >= 0 and x != target and not blocked[x] and cost[x, a] < np.inf:
            value[x, a] = cost[x, a]
            dx = abs(x % nx - sx)
            dy = abs(x // nx - sy)
            h = weight * (max(dx, dy) + root2 * min(dx, dy))
            size = _heap_push(keys, items, size, cost[x, a] + h, x * 8 + a)
    while size > 0:
        size = _heap_pop(keys, items, size)
        w = items[size] // 8
        b = items[size] % 8
        e = value[w, b]
        if w == start:
            if _turn_ok(head, b, turn):
                return ctg, via, b
            continue  # a path never passes back through its start
        for a in range(8):
            if not _turn_ok(a, b, turn) or ctg[w, a] < np.inf:
                continue
            ctg[w, a] = e
            via[w, a] = b
            x = neighbor[w, (a + 4) % 8]
            if x < 0 or x == target or blocked[x]:
                continue
            ex = cost[x, a] + e
            if ex < np.inf:
                value[x, a] = ex
                dx = abs(x % nx - sx)
                dy = abs(x // nx - sy)
                h = weight * (max(dx, dy) + root2 * min(dx, dy))
                size = _heap_push(keys, items, size, ex + h, x * 8 + a)
    return ctg, via, -1


@njit(cache=True, nogil=True)
def cost_to_go(neighbor, cost, target, turn, blocked):
    """Reverse Dijkstra over (node, incoming heading) states.

    Returns ``ctg[u, a]``: the least cost from ``u`` to ``target`` for a UAV that reached
    ``u`` with heading ``a``, obeying the turning rule (``inf`` where none exists). Nodes
    with ``blocked[u]`` set may not be entered (the target never counts as blocked).
    Revisits are not excluded; callers check the extracted path.
    """
    return _reverse_search(neighbor, cost, 1, 1.0, 0.0, -1, -1, target, turn, blocked)[0]


@njit(cache=True)
def descend(neighbor, cost, ctg, start, head, target, turn, max_len):
    """Follow ``ctg`` greedily from ``start`` (heading ``head``) to the target.

    Returns the nodes of the path (empty when the target cannot be reached). Ties go to the
    lowest direction index, so the path is deterministic.
    """
    path = np.empty(max_len, dtype=np.int64)
    path[0] = start
    n = 1
    s = start
    hd = head
    while s != target:
        best = np.inf
        best_d = -1
        for d in range(8):
            u = neighbor[s, d]
            if u < 0 or not _turn_ok(hd, d, turn):
                continue
            v = cost[s, d] + ctg[u, d]
            if v < best:
                best = v
                best_d = d
        if best_d < 0 or n == max_len:
            return path[:0]
        s = neighbor[s, best_d]
        hd = best_d
        path[n] = s
        n += 1
    return path[:n]


@njit(cache=True)
def node_cost_to_go(neighbor, cost, target, blocked):
    """Reverse Dijkstra over nodes alone (no turning rule): a lower bound of :func:`cost_to_go`."""
    n = neighbor.shape[0]
    h = np.full(n, np.inf)
    done = np.zeros(n, dtype=np.bool_)
    cap = 8 * n + 8
    keys = np.empty(cap)
    items = np.empty(cap, dtype=np.int64)
    h[target] = 0.0
    size = _heap_push(keys, items, 0, 0.0, target)
    while size > 0:
        size = _heap_pop(keys, items, size)
        g = keys[size]
        v = items[size]
        if done[v]:
            continue
        done[v] = True
        for b in range(8):
            u = neighbor[v, (b + 4) % 8]
            if u < 0 or done[u] or blocked[u]:
                continue
            gu = g + cost[u, b]
            if gu < h[u]:
                h[u] = gu
                size = _heap_push(keys, items, size, gu, u)
    return h


@njit(cache=True, parallel=True)
def node_cost_to_go_many(neighbor, cost, targets, blocked):
    """:func:`node_cost_to_go` towards each of ``targets`` (in parallel), float32 ``(T, n)``."""
    out = np.empty((targets.shape[0], neighbor.shape[0]), dtype=np.float32)
    for k in prange(targets.shape[0]):
        out[k] = node_cost_to_go(neighbor, cost, targets[k], blocked).astype(np.float32)
    return out


@njit(cache=True, nogil=True)
def can_reach(neighbor, cost, start, target, blocked):
    """Whether ``target`` can be reached from ``start`` at all, turns ignored, without
    entering a ``blocked`` node (the target excepted): a cheap test before a search that
    would otherwise exhaust every (node, heading) state to prove it cannot."""
    n = neighbor.shape[0]
    seen = np.zeros(n, dtype=np.bool_)
    queue = np.empty(n, dtype=np.int64)
    queue[0] = start
    seen[start] = True
    head = 0
    tail = 1
    while head < tail:
        v = queue[head]
        head += 1
        if v == target:
            return True
        for d in range(8):
            u = neighbor[v, d]
            if u < 0 or seen[u] or not cost[v, d] < np.inf or (blocked[u] and u != target):
                continue
            seen[u] = True
            queue[tail] = u
            tail += 1
    return False


@njit(cache=True, nogil=True)
def astar_path(neighbor, cost, nx, spacing, fuel_weight, start, head, target, turn, blocked):
    """The cheapest turn-constrained path ``start -> target``: :func:`_reverse_search`
    with ``start``. Returns the nodes (empty when the target cannot be reached);
    revisits are not excluded."""
    _, via, d = _reverse_search(neighbor, cost, nx, spacing, fuel_weight, start, head, target,
                                turn, blocked)
    if d < 0:
        return np.empty(0, dtype=np.int64)
    n = neighbor.shape[0]
    out = np.empty(n + 1, dtype=np.int64)
    out[0] = start
    k = 1
    s = start
    while True:
        u = neighbor[s, d]
        out[k] = u
        k += 1
        if u == target or k > n:
            break
        d = via[u, d]
        s = u
    return out[:k]
