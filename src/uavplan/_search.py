"""Numba kernels of the exact searches on the turn-constrained mesh: reverse Dijkstra and A*
over (node, heading) states, the node-only lower bound, reachability, and the branch and
bound over simple paths.

Used by the ``exact`` and ``prioritized`` planners, the conflict repair and the colonies'
cost-to-go heuristic. The conventions are the mesh's (:mod:`uavplan.mesh`): node ``n`` has
mesh coordinates ``(n % nx, n // nx)``; direction ``d`` is one of 8 headings
counter-clockwise from east; ``neighbor[n, d]`` is -1 off the mesh; ``cost[n, d]`` is
``inf`` where there is no edge; a heading of -1 means "no heading yet"; ``turn`` is the
largest heading change in 45-degree steps. Each kernel has a slow twin in
``tests/naive.py``.
"""

from __future__ import annotations

import itertools
import os
import threading
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor

import numba
import numpy as np
from numba import njit

from .mesh import allowed_turn

__all__ = ["cost_to_go", "node_cost_to_go", "node_cost_to_go_in", "incoming_cost", "can_reach",
           "astar_path", "simple_bnb", "on_threads"]


_POOLS: dict[tuple[int, int], ThreadPoolExecutor] = {}


def _pool(n: int) -> ThreadPoolExecutor:
    """The process's pool of ``n`` threads, kept for the next call (starting them cost a
    replan about 1.5 ms); a forked child starts its own."""
    key = (os.getpid(), n)
    pool = _POOLS.get(key)
    if pool is None:
        pool = _POOLS.setdefault(key, ThreadPoolExecutor(n, thread_name_prefix="uavplan"))
    return pool


def on_threads(search: Callable, jobs: Sequence, parallel: bool = True) -> list:
    """``[search(job) for job in jobs]``, on as many threads as numba uses (the searches'
    kernels release the GIL), or on the calling thread unless ``parallel`` (work too
    small to pay for the pool); the results do not depend on the thread count. The
    calling thread takes jobs too (:func:`on_lanes`), so a pool thread that a busy core
    holds back delays only the job it has taken, if any."""
    n = min(len(jobs), numba.get_num_threads()) if parallel else 1
    if n <= 1:
        return [search(job) for job in jobs]
    out = [None] * len(jobs)
    claim = itertools.count()  # next() on it is atomic: each job is taken once

    def lane(_: int) -> None:
        while (k := next(claim)) < len(jobs):
            out[k] = search(jobs[k])

    on_lanes(lane, n)
    return out


def on_lanes(lane: Callable[[int], None], n_lanes: int) -> None:
    """``lane(0)``, ..., ``lane(n_lanes - 1)`` at once: lane 0 on the calling thread, the
    others on a pool's threads. The lanes share their work (their kernels release the
    GIL), so once lane 0 is done a lane that has not started yet is not waited for."""
    if n_lanes <= 1:
        lane(0)
        return
    others = [_pool(n_lanes - 1).submit(lane, k) for k in range(1, n_lanes)]
    try:
        lane(0)
    finally:
        for f in others:
            if not f.cancel():
                f.result()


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
            if allowed_turn(head, b, turn):
                return ctg, via, b
            continue  # a path never passes back through its start
        for a in range(8):
            if not allowed_turn(a, b, turn) or ctg[w, a] < np.inf:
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
    # typed values, not literals: literals would compile _reverse_search a second time
    one, free = np.int64(1), np.int64(-1)
    return _reverse_search(neighbor, cost, one, 1.0, 0.0, free, free, target, turn, blocked)[0]


@njit(cache=True, nogil=True)
def incoming_cost(neighbor, cost):
    """``(cost_in, cheapest)``: ``cost_in[v, b]`` is the cost of the move into ``v`` with
    heading ``b`` (from its neighbour ``neighbor[v, b + 4]``), ``inf`` where there is none,
    and ``cheapest`` its least entry. A reverse search reads ``v``'s own row instead of one
    row per neighbour, and sizes its buckets by ``cheapest``."""
    n = neighbor.shape[0]
    cost_in = np.empty((n, 8))
    cheapest = np.inf
    for v in range(n):
        for b in range(8):
            u = neighbor[v, (b + 4) % 8]
            cost_in[v, b] = cost[u, b] if u >= 0 else np.inf
            cheapest = min(cheapest, cost_in[v, b])
    return cost_in, cheapest


def node_cost_to_go(neighbor, cost, target, blocked) -> np.ndarray:
    """Reverse Dijkstra over nodes alone (no turning rule): a lower bound of :func:`cost_to_go`."""
    return node_cost_to_go_in(neighbor, *incoming_cost(neighbor, cost), target, blocked)


_WORK = threading.local()

#: Buckets of the node search's window (:func:`node_cost_to_go_in`), each as wide as the
#: cheapest move: costs up to this many such moves ahead go into buckets, dearer ones
#: (moves through threats) into a heap until the window reaches them.
WINDOW_BUCKETS = 256


def node_cost_to_go_in(neighbor, cost_in, cheapest, target, blocked) -> np.ndarray:
    """:func:`node_cost_to_go` given :func:`incoming_cost`'s table and its least entry
    ``cheapest`` (made once for many targets): :func:`_node_search` with the calling
    thread's scratch arrays, kept for its next search (made afresh, each search's memory
    came from the system again: 100 targets on 501 x 501, 200,000 page faults)."""
    work = getattr(_WORK, "arrays", None)
    cap = 8 * neighbor.shape[0] + 8
    if work is None or work[0].shape[0] != cap:
        work = (np.empty(cap), np.empty(cap, dtype=np.int64), np.empty(cap, dtype=np.int64),
                np.empty(cap), np.empty(cap, dtype=np.int64))
        _WORK.arrays = work
    return _node_search(neighbor, cost_in, cheapest, target, blocked, work)


@njit(cache=True, nogil=True)
def _node_search(neighbor, cost_in, cheapest, target, blocked, work):
    """:func:`node_cost_to_go_in` in the scratch arrays ``work``.

    A Dijkstra whose queue is buckets as wide as the cheapest move (Dial's, with a heap
    for what lies beyond :data:`WINDOW_BUCKETS`): a move out of a bucket always lands in
    a later one, so each node of a bucket is settled when its bucket is reached, in any
    order. Each node's cost is the least over its settled neighbours of theirs plus the
    move, as a heap's Dijkstra finds it: the same table, bit for bit, about 1.6 times as
    fast on 501 x 501. With a move that costs nothing (``threat_weight`` 1) the heap
    alone orders the search."""
    n = neighbor.shape[0]
    h = np.full(n, np.inf)
    h[target] = 0.0
    # the queue's entries: node, cost, the next one in its bucket (first in, first out)
    keys, items, node_of, key_of, nxt = work
    if not cheapest > 0.0:
        return _node_search_heap(neighbor, cost_in, target, blocked, h, keys, items)
    width = cheapest * (1.0 - 1e-6)  # below the cheapest move, by far more than rounding
    nb = WINDOW_BUCKETS
    first = np.full(nb, -1, dtype=np.int64)
    last = np.full(nb, -1, dtype=np.int64)
    node_of[0] = target
    key_of[0] = 0.0
    nxt[0] = -1
    first[0] = last[0] = 0
    count = 1
    in_window = 1
    waiting = 0  # entries in the heap beyond the window (keys: costs, items: entries)
    k = 0  # the bucket being settled, counted from the target's
    while in_window > 0 or waiting > 0:
        if in_window == 0:
            k = int(keys[0] / width)
        while waiting > 0 and int(keys[0] / width) < k + nb:
            waiting = _heap_pop(keys, items, waiting)
            e = items[waiting]
            q = int(key_of[e] / width) % nb
            nxt[e] = -1
            if first[q] < 0:
                first[q] = e
            else:
                nxt[last[q]] = e
            last[q] = e
            in_window += 1
        e = first[k % nb]
        first[k % nb] = -1
        while e >= 0:
            in_window -= 1
            later = nxt[e]
            v = node_of[e]
            g = key_of[e]
            if g <= h[v]:  # else settled at a lower cost already
                for b in range(8):
                    u = neighbor[v, (b + 4) % 8]
                    if u < 0 or blocked[u]:
                        continue
                    gu = g + cost_in[v, b]
                    if gu < h[u]:
                        h[u] = gu
                        node_of[count] = u
                        key_of[count] = gu
                        kb = int(gu / width)
                        if kb < k + nb:
                            q = kb % nb
                            nxt[count] = -1
                            if first[q] < 0:
                                first[q] = count
                            else:
                                nxt[last[q]] = count
                            last[q] = count
                            in_window += 1
                        else:
                            waiting = _heap_push(keys, items, waiting, gu, np.int64(count))
                        count += 1
            e = later
        k += 1
    return h


@njit(cache=True, nogil=True)
def _node_search_heap(neighbor, cost_in, target, blocked, h, keys, items):
    """:func:`node_cost_to_go_in` ordered by a heap alone (``h`` holds the target's 0)."""
    size = _heap_push(keys, items, np.int64(0), 0.0, np.int64(target))  # typed: one signature
    while size > 0:
        size = _heap_pop(keys, items, size)
        g = keys[size]
        v = items[size]
        if g > h[v]:
            continue  # settled at a lower cost already (costs are not negative)
        for b in range(8):
            u = neighbor[v, (b + 4) % 8]
            if u < 0 or blocked[u]:
                continue
            gu = g + cost_in[v, b]
            if gu < h[u]:
                h[u] = gu
                size = _heap_push(keys, items, size, gu, np.int64(u))
    return h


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


@njit(cache=True, nogil=True)
def simple_bnb(neighbor, cost, ctg, start, head, target, turn, blocked, budget):
    """Depth-first branch and bound over simple paths, moves tried cheapest-first."""
    n = neighbor.shape[0]
    visited = np.zeros(n, dtype=np.bool_)
    path = np.empty(n, dtype=np.int64)
    dirs = np.empty(n, dtype=np.int64)
    # per depth: the sorted moves still to try
    order = np.empty((n, 8), dtype=np.int64)
    n_opt = np.zeros(n, dtype=np.int64)
    nxt = np.zeros(n, dtype=np.int64)
    g = np.zeros(n + 1)
    best = np.inf
    best_path = np.empty(0, dtype=np.int64)
    path[0] = start
    dirs[0] = head
    visited[start] = True
    depth = 0
    expanded = 0
    fresh = True
    while depth >= 0 and expanded < budget:
        s = path[depth]
        if fresh:
            expanded += 1
            m = 0
            keys = np.empty(8)
            for d in range(8):
                u = neighbor[s, d]
                if u < 0 or visited[u] or (blocked[u] and u != target):
                    continue
                if not allowed_turn(dirs[depth], d, turn):
                    continue
                f = g[depth] + cost[s, d] + ctg[u, d]
                if not f < best:
                    continue
                j = m
                while j > 0 and keys[j - 1] > f:
                    keys[j] = keys[j - 1]
                    order[depth, j] = order[depth, j - 1]
                    j -= 1
                keys[j] = f
                order[depth, j] = d
                m += 1
            n_opt[depth] = m
            nxt[depth] = 0
            fresh = False
        if nxt[depth] == n_opt[depth]:
            visited[s] = depth == 0
            depth -= 1
            continue
        d = order[depth, nxt[depth]]
        nxt[depth] += 1
        u = neighbor[s, d]
        gu = g[depth] + cost[s, d]
        if not gu + ctg[u, d] < best:
            continue
        if u == target:
            best = gu
            best_path = np.empty(depth + 2, dtype=np.int64)
            for q in range(depth + 1):  # (a slice copy costs seconds of compiling)
                best_path[q] = path[q]
            best_path[depth + 1] = u
            continue
        depth += 1
        path[depth] = u
        dirs[depth] = d
        g[depth] = gu
        visited[u] = True
        fresh = True
    return best_path
