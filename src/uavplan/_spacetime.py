"""Numba kernels of the space-time deconfliction: where the UAVs already scheduled are, and
when a UAV may pass each point of its path without coming too close to them.

*Occupancy.* The scheduled UAVs' positions, sampled every ``step_s``, are kept in a grid of
square cells and time buckets (per cell and bucket a linked list of samples: a time
span, a position, an owner; a UAV's samples span one instant; a sample that spanned
more would be kept in every bucket it spans), so that a question about one instant
looks only at the samples of its bucket. A UAV
at point ``p`` at time ``t`` is *blocked* when a sample within ``radius_km`` of ``p`` spans
a time within ``half_s`` of ``t`` (``radius_km`` is the separation plus what the sampling
and the knots' spacing can hide; ``half_s`` half the sampling step and what the knots'
spacing hides in time).

*Schedule.* Along a UAV's path, knots at arc lengths ``s[0] = 0 < ... < s[K] = L`` and
points ``xy[k]``: the times it may pass knot ``k`` form a union of intervals, reached from
those of knot ``k - 1`` at a speed in ``[vmin[k-1], vmax[k-1]]`` and not blocked at knot
``k``. A forward sweep keeps each knot's intervals (at most ``MAX_INTERVALS``); a backward
pass from the arrival picks each knot's time, keeping the speed of the stretch after it
whenever that is allowed, so that speeds change only where they must.
"""

from __future__ import annotations

import threading

import numpy as np
from numba import njit

from ._arrays import grown_rows
from ._search import _heap_pop, _heap_push
from .mesh import allowed_turn

#: Reachable time intervals kept per knot (the earliest ones).
MAX_INTERVALS = 48
#: Points of each move the timed search checks (its quarter points, the last its node).
EDGE_CHECKS = 4
#: The timed search does not step back onto any of the last this many nodes of its path.
LOOP_CHECK = 16


@njit(cache=True, nogil=True)
def new_grid(x0, y0, cell_km, nx, ny, capacity, t0_s, bucket_s, nt):
    """An empty occupancy grid: ``(head, meta, samples, nxt)``; ``meta`` holds the
    origin, the cell size, the grid's shape, the number of samples, and the time buckets
    (the first's start, their length, how many: times before and after fall in the first
    and the last), ``samples`` rows ``(t_from, t_to, x, y, owner)``: the owner is near
    ``(x, y)`` from ``t_from`` to ``t_to``. ``capacity`` counts a sample once per bucket
    it spans."""
    head = np.full(nx * ny * nt, -1, dtype=np.int32)
    meta = np.array([x0, y0, cell_km, nx, ny, 0.0, t0_s, bucket_s, nt])
    samples = np.empty((capacity, 5))
    nxt = np.empty(capacity, dtype=np.int32)
    return head, meta, samples, nxt


@njit(cache=True, nogil=True)
def _cell(meta, x, y):
    i = int(np.floor((x - meta[0]) / meta[2]))
    j = int(np.floor((y - meta[1]) / meta[2]))
    nx, ny = int(meta[3]), int(meta[4])
    return min(max(i, 0), nx - 1), min(max(j, 0), ny - 1)


@njit(cache=True, nogil=True)
def _bucket(meta, t):
    b = (t - meta[6]) / meta[7]
    nt = int(meta[8])
    if not b > 0.0:  # before the first, or NaN
        return 0
    if b >= nt:
        return nt - 1
    return int(b)


@njit(cache=True, nogil=True)
def _put(head, meta, samples, nxt, t_from, t_to, x, y, owner):
    i, j = _cell(meta, x, y)
    cells = int(meta[3]) * int(meta[4])
    for b in range(_bucket(meta, t_from), _bucket(meta, t_to) + 1):
        n = int(meta[5])
        if n == samples.shape[0]:
            raise ValueError("the occupancy grid is full")
        c = b * cells + j * int(meta[3]) + i
        samples[n, 0], samples[n, 1], samples[n, 2], samples[n, 3], samples[n, 4] = (
            t_from, t_to, x, y, owner)
        nxt[n] = head[c]
        head[c] = n
        meta[5] = n + 1


@njit(cache=True, nogil=True)
def add_samples(head, meta, samples, nxt, track, owner):
    """Put a UAV's sampled positions (rows ``t, x, y``) into the grid as ``owner``'s."""
    for r in range(track.shape[0]):
        if np.isfinite(track[r, 1]):
            _put(head, meta, samples, nxt, track[r, 0], track[r, 0], track[r, 1], track[r, 2],
                 owner)


@njit(cache=True, nogil=True)
def _blocked_times(head, meta, samples, nxt, px, py, radius, half, skip, t_lo, t_hi, out):
    """The time spans near ``(px, py)`` of owners whose ``skip`` flag is not set, of the
    buckets from ``t_lo - half`` to ``t_hi + half``, as rows ``(t_from - half, t_to +
    half)`` of ``out`` sorted by their start; returns how many. A span that overlaps the
    one found just before it (most often the next sample of the same UAV) is merged into
    it, so the rows cover the same times, in fewer rows to sort (a span kept in several
    buckets may come more than once)."""
    nx = int(meta[3])
    cells = nx * int(meta[4])
    i0, j0 = _cell(meta, px - radius, py - radius)
    i1, j1 = _cell(meta, px + radius, py + radius)
    r2 = radius * radius
    m = 0
    for b in range(_bucket(meta, t_lo - half), _bucket(meta, t_hi + half) + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                k = head[b * cells + j * nx + i]
                while k >= 0:
                    dx = samples[k, 2] - px
                    dy = samples[k, 3] - py
                    if dx * dx + dy * dy < r2 and not skip[int(samples[k, 4])]:
                        a = samples[k, 0] - half
                        z = samples[k, 1] + half
                        if m > 0 and a <= out[m - 1, 1] and z >= out[m - 1, 0]:
                            # overlaps the last span (the next sample of the same pass,
                            # as a rule): one span, their union
                            out[m - 1, 0] = min(out[m - 1, 0], a)
                            out[m - 1, 1] = max(out[m - 1, 1], z)
                        else:
                            if m == out.shape[0]:
                                out = grown_rows(out, m)
                            out[m, 0] = a
                            out[m, 1] = z
                            m += 1
                    k = nxt[k]
    _sort_spans(out, m)
    return out, m


@njit(cache=True, nogil=True)
def _sort_spans(out, m):
    """Sort rows ``0 .. m - 1`` of ``out`` by their first column, in place: a heapsort
    (numba's ``argsort`` costs seconds of compiling for what this does)."""
    for step in range(m // 2 + m - 1):
        if step < m // 2:  # heapify: sift each parent down
            root, end = m // 2 - 1 - step, m
        else:  # move the largest behind the heap, sift the new root down
            end = m - 1 - (step - m // 2)
            out[0, 0], out[end, 0] = out[end, 0], out[0, 0]
            out[0, 1], out[end, 1] = out[end, 1], out[0, 1]
            root = 0
        while True:
            child = 2 * root + 1
            if child >= end:
                break
            if child + 1 < end and out[child + 1, 0] > out[child, 0]:
                child += 1
            if out[root, 0] >= out[child, 0]:
                break
            out[root, 0], out[child, 0] = out[child, 0], out[root, 0]
            out[root, 1], out[child, 1] = out[child, 1], out[root, 1]
            root = child


@njit(cache=True, nogil=True)
def _free_parts(lo, hi, spans, m, out_lo, out_hi, cap):
    """``[lo, hi]`` less the ``spans`` (sorted by their start): the parts, at most ``cap``,
    written to ``out_*`` from index 0; returns how many."""
    n = 0
    cur = lo
    for q in range(m):
        a = spans[q, 0]
        b = spans[q, 1]
        if b < cur:
            continue
        if a > hi:
            break
        if a > cur and n < cap:
            out_lo[n] = cur
            out_hi[n] = min(a, hi)
            n += 1
        cur = max(cur, b)
        if cur > hi:
            break
    if cur <= hi and n < cap:
        out_lo[n] = cur
        out_hi[n] = hi
        n += 1
    return n


@njit(cache=True, nogil=True)
def schedule(s_km, xy, vmin, vmax, t_dep, t_arr, head, meta, samples, nxt, radius, half,
             skip_at):
    """The times to pass each knot (see the module's description), or an empty array when
    no schedule avoids the blocked times.

    ``vmin[k]``, ``vmax[k]`` bound the speed (m/s) from knot ``k`` to ``k + 1``; the UAV
    leaves knot 0 at ``t_dep`` and reaches the last at ``t_arr``. ``skip_at[k]`` are the
    owners whose samples do not block knot ``k`` (``skip_at`` is ``(K + 1, owners)``: the
    exemptions near a shared start or target).
    """
    n_knots = s_km.shape[0]
    length = s_km[n_knots - 1]
    cap = MAX_INTERVALS
    r_lo = np.empty((n_knots, cap))
    r_hi = np.empty((n_knots, cap))
    count = np.zeros(n_knots, dtype=np.int64)
    r_lo[0, 0] = t_dep
    r_hi[0, 0] = t_dep
    count[0] = 1
    # the latest and earliest time each knot can be passed and still arrive at t_arr
    late = np.empty(n_knots)
    early = np.empty(n_knots)
    late[n_knots - 1] = early[n_knots - 1] = t_arr
    for k in range(n_knots - 2, -1, -1):
        ds = (s_km[k + 1] - s_km[k]) * 1000.0
        late[k] = late[k + 1] - ds / vmax[k]
        early[k] = early[k + 1] - ds / vmin[k]
    times = np.empty((64, 2))
    cand_lo = np.empty(cap)
    cand_hi = np.empty(cap)
    part_lo = np.empty(cap)
    part_hi = np.empty(cap)
    for k in range(1, n_knots):
        ds = (s_km[k] - s_km[k - 1]) * 1000.0
        # reachable from knot k - 1, merged
        nc = 0
        for q in range(count[k - 1]):
            a = r_lo[k - 1, q] + ds / vmax[k - 1]
            b = r_hi[k - 1, q] + ds / vmin[k - 1]
            a = max(a, early[k])
            b = min(b, late[k])
            if a > b:
                continue
            if nc > 0 and a <= cand_hi[nc - 1]:
                cand_hi[nc - 1] = max(cand_hi[nc - 1], b)
            elif nc < cap:
                cand_lo[nc] = a
                cand_hi[nc] = b
                nc += 1
        if nc == 0:
            return np.empty(0)
        if k == n_knots - 1:  # the target: its own exemptions, and the arrival fixed
            ok = False
            for q in range(nc):
                if cand_lo[q] - 1e-9 <= t_arr <= cand_hi[q] + 1e-9:
                    ok = True
            if not ok:
                return np.empty(0)
        times, m = _blocked_times(head, meta, samples, nxt, xy[k, 0], xy[k, 1], radius, half,
                                  skip_at[k], cand_lo[0], cand_hi[nc - 1], times)
        n = 0
        for q in range(nc):
            got = _free_parts(cand_lo[q], cand_hi[q], times, m, part_lo, part_hi, cap - n)
            for g in range(got):
                r_lo[k, n] = part_lo[g]
                r_hi[k, n] = part_hi[g]
                n += 1
            if n == cap:
                break
        if n == 0:
            return np.empty(0)
        count[k] = n
    last = n_knots - 1
    inside = False
    for q in range(count[last]):
        if r_lo[last, q] - 1e-9 <= t_arr <= r_hi[last, q] + 1e-9:
            inside = True
    if not inside:
        return np.empty(0)
    # backwards: keep the speed of the stretch after each knot where it is allowed
    out = np.empty(n_knots)
    out[last] = t_arr
    slope = (t_arr - t_dep) / (length * 1000.0) if length > 0 else 0.0
    for k in range(last - 1, -1, -1):
        ds = (s_km[k + 1] - s_km[k]) * 1000.0
        lo = out[k + 1] - ds / vmin[k]
        hi = out[k + 1] - ds / vmax[k]
        want = out[k + 1] - ds * slope
        best = np.inf
        pick = want
        tol = 1e-9 * max(1.0, abs(out[k + 1]))  # the sweep's rounding
        for q in range(count[k]):
            a = max(lo, r_lo[k, q])
            b = min(hi, r_hi[k, q])
            if a > b + tol:
                continue
            x = min(max(want, a), max(a, b))
            if abs(x - want) < best:
                best = abs(x - want)
                pick = x
        if best == np.inf:
            return np.empty(0)
        out[k] = pick
        if ds > 0 and abs(pick - want) > 1e-9:
            slope = (out[k + 1] - pick) / ds
    out[0] = t_dep
    return out


@njit(cache=True, nogil=True)
def _move_blocked(head, meta, samples, nxt, points, half, skip_start, skip_end, skip_path):
    """Whether any of a move's ``points`` (rows ``(x, y, t, clearance, exemptions)``) is
    blocked: a sample lies within the point's clearance of it and ``half`` of its time,
    and its owner is not exempt there (in ``skip_start``, ``skip_end`` or ``skip_path`` as
    the last column is 0, 1 or 2). One walk over the cells and buckets the points reach
    together (they lie within a move of each other), each sample tried against each."""
    m = points.shape[0]
    reach = 0.0
    x0 = x1 = points[0, 0]
    y0 = y1 = points[0, 1]
    t_lo = t_hi = points[0, 2]
    for q in range(m):  # one pass (reductions over the columns cost more than the walk)
        reach = max(reach, points[q, 3])
        x0, x1 = min(x0, points[q, 0]), max(x1, points[q, 0])
        y0, y1 = min(y0, points[q, 1]), max(y1, points[q, 1])
        t_lo, t_hi = min(t_lo, points[q, 2]), max(t_hi, points[q, 2])
    nx = int(meta[3])
    cells = nx * int(meta[4])
    i0, j0 = _cell(meta, x0 - reach, y0 - reach)
    i1, j1 = _cell(meta, x1 + reach, y1 + reach)
    for b in range(_bucket(meta, t_lo - half), _bucket(meta, t_hi + half) + 1):
        for j in range(j0, j1 + 1):
            for i in range(i0, i1 + 1):
                k = head[b * cells + j * nx + i]
                while k >= 0:
                    # most samples of a bucket are at other times than the move: one test
                    if samples[k, 0] - half < t_hi and t_lo < samples[k, 1] + half:
                        owner = int(samples[k, 4])
                        for q in range(m):
                            t = points[q, 2]
                            if not samples[k, 0] - half < t < samples[k, 1] + half:
                                continue
                            dx = samples[k, 2] - points[q, 0]
                            dy = samples[k, 3] - points[q, 1]
                            if dx * dx + dy * dy >= points[q, 3] * points[q, 3]:
                                continue
                            which = points[q, 4]
                            skip = skip_start if which == 0.0 else (
                                skip_end if which == 1.0 else skip_path)
                            if not skip[owner]:
                                return True
                    k = nxt[k]
    return False


_WORK = threading.local()


def search_work(n_nodes: int) -> tuple:
    """Scratch arrays of :func:`timed_astar` on a mesh of ``n_nodes`` nodes, kept (per
    thread) for the next search: clearing eight states a node for every search cost more
    than most searches (100 UAVs on 501 x 501: 48 MB a search)."""
    work = getattr(_WORK, "arrays", None)
    states = 8 * n_nodes + 1
    if work is None or work[1].shape[0] != states:
        cap = 16 * n_nodes + 16
        work = (np.zeros(states + 1, dtype=np.int64), np.empty(states), np.empty(states),
                np.empty(states, dtype=np.int64), np.empty(cap), np.empty(cap, dtype=np.int64))
        _WORK.arrays = work
    return work


@njit(cache=True, nogil=True)
def timed_astar(neighbor, cost, step_km, nx, spacing, h, start, head, target, turn, t0_s,
                s_per_km, head_g, meta, samples, nxt, radius, half, skip_start, skip_end,
                skip_path, exempt_km, budget, near_radius, near_km, work):
    """The cheapest path ``start -> target`` (moves obeying the turning rule, ``head`` the
    heading into ``start``) whose moves (at :data:`EDGE_CHECKS` points each, the last its
    node) are not blocked when a UAV leaving ``start`` at
    ``t0_s`` and flying ``s_per_km`` seconds a km passes them; ``h`` is a lower bound of
    each node's cost to the target. Within ``exempt_km`` of the start (the target) the
    samples of the owners in ``skip_start`` (``skip_end``) do not block, elsewhere those in
    ``skip_path`` (the UAV's own: its holding circle); within ``near_km``
    of them the clearance is ``near_radius`` instead of ``radius`` (a wide berth away from
    the ends keeps the path clear when it is flown a little faster or slower than assumed;
    at the ends there may be no room for it). Returns the nodes (empty when none is found
    within ``budget`` expansions). ``work`` is :func:`search_work`'s scratch."""
    n = neighbor.shape[0]
    stamp, g, length, parent, keys, items = work
    cap = keys.shape[0]
    stamp[-1] += 1  # this search's stamp: a state's g is set only where it is the stamp
    now = stamp[-1]
    root = n * 8  # the start, with its own heading
    stamp[root] = now
    g[root] = 0.0
    length[root] = 0.0
    parent[root] = -1
    size = _heap_push(keys, items, np.int64(0), h[start], np.int64(root))
    sx, sy = (start % nx) * spacing, (start // nx) * spacing
    tx, ty = (target % nx) * spacing, (target // nx) * spacing
    e2 = exempt_km * exempt_km
    n2 = near_km * near_km
    points = np.empty((EDGE_CHECKS, 5))  # a move's checks: x, y, t, clearance, exemptions
    expanded = 0
    while size > 0 and expanded < budget:
        size = _heap_pop(keys, items, size)
        key = items[size]
        f = keys[size]
        node = start if key == root else key // 8
        hd = head if key == root else key % 8
        if f > g[key] + h[node] + 1e-9:
            continue  # a stale entry
        expanded += 1
        if node == target:
            out = np.empty(n + 1, dtype=np.int64)
            m = 0
            while key >= 0:
                out[m] = start if key == root else key // 8
                m += 1
                key = parent[key]
            return out[:m][::-1].copy()
        for d in range(8):
            u = neighbor[node, d]
            if u < 0 or not allowed_turn(hd, d, turn) or not cost[node, d] < np.inf:
                continue
            gu = g[key] + cost[node, d]
            ku = u * 8 + d
            if stamp[ku] == now and not gu < g[ku]:
                continue
            # no loop back onto the path's last LOOP_CHECK nodes (a path visits a node once)
            back = key
            loop = False
            for _ in range(LOOP_CHECK):
                if back < 0:
                    break
                if (start if back == root else back // 8) == u:
                    loop = True
                    break
                back = parent[back]
            if loop:
                continue
            su = length[key] + step_km[d]
            # the move checked at its quarter points, the node it ends at the last
            ox, oy = (node % nx) * spacing, (node // nx) * spacing
            ux, uy = (u % nx) * spacing, (u // nx) * spacing
            for q in range(EDGE_CHECKS):
                f = (q + 1) / EDGE_CHECKS
                px, py = ox + f * (ux - ox), oy + f * (uy - oy)
                ds2 = (px - sx) ** 2 + (py - sy) ** 2
                dt2 = (px - tx) ** 2 + (py - ty) ** 2
                points[q, 0] = px
                points[q, 1] = py
                points[q, 2] = t0_s + (length[key] + f * step_km[d]) * s_per_km
                points[q, 3] = near_radius if min(ds2, dt2) < n2 else radius
                points[q, 4] = 0.0 if ds2 < e2 else (1.0 if dt2 < e2 else 2.0)
            hit = _move_blocked(head_g, meta, samples, nxt, points, half, skip_start, skip_end,
                                skip_path)
            if hit:
                continue
            stamp[ku] = now
            g[ku] = gu
            length[ku] = su
            parent[ku] = key
            if size == cap:
                break
            size = _heap_push(keys, items, size, gu + h[u], ku)
    return np.empty(0, dtype=np.int64)
