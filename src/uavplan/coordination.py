"""Coordination decider (SPEC §4): arrival windows, the team ETA, speeds and deconfliction.

Times are seconds on the mission clock. A candidate of flown length ``L`` (km) of a UAV
that can start it at ``offset_s`` with speeds ``[vmin, vmax]`` (m/s) can arrive at any
time in ``[offset_s + L / vmax, offset_s + L / vmin]`` (Eq. 4).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "Option",
    "Decision",
    "union",
    "intersect",
    "decide",
    "shared_nodes",
    "crossings",
    "team_conflicts",
]

Interval = tuple[float, float]


@dataclass(frozen=True, eq=False)
class Option:
    """One candidate path of one UAV as the decider sees it."""

    nodes: np.ndarray
    cost: float
    length_km: float  # flown (smoothed) length: what the timing uses


@dataclass(frozen=True)
class Decision:
    """The decider's answer.

    ``status`` is ``"ok"``, ``"hold"`` (some UAVs fly holding loops to arrive together),
    ``"no_simultaneous_arrival"`` (``eta_s`` is ``None``; ``windows`` says why) or
    ``"infeasible"`` (some UAV has no candidate at all).
    """

    status: str
    eta_s: float | None
    choice: list[int | None]
    speed_mps: list[float | None]
    hold: list[tuple[int, float] | None]  # (loops, radius_km) per UAV
    windows: list[list[Interval]]  # S_i per UAV (Eq. 5)
    common: list[Interval]  # S (Eq. 6)
    conflicts: list[tuple[int, int, int]] = field(default_factory=list)  # (i, j, shared nodes)


def union(intervals) -> list[Interval]:
    """Sorted, disjoint union of closed intervals."""
    out: list[list[float]] = []
    for lo, hi in sorted(intervals):
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    return [(a, b) for a, b in out]


def intersect(a: list[Interval], b: list[Interval]) -> list[Interval]:
    """Intersection of two sorted disjoint interval lists."""
    out, i, j = [], 0, 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if lo <= hi:
            out.append((lo, hi))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


def _window(opt: Option, vmin: float, vmax: float, offset: float) -> Interval:
    m = opt.length_km * 1000.0
    return offset + m / vmax, offset + m / vmin


def _hold_from(opt: Option, vmax: float, radius_km: float, offset: float) -> float:
    """Earliest arrival with at least one holding loop of radius >= ``radius_km``."""
    return offset + (opt.length_km + 2.0 * math.pi * radius_km) * 1000.0 / vmax


def _hold_plan(opt, vmin, vmax, radius_km, flight_s) -> tuple[float, tuple[int, float]]:
    """Speed and (loops, radius) that fill ``flight_s`` exactly with loops plus the path."""
    loop = 2.0 * math.pi * radius_km
    v = min(max(vmin, (opt.length_km + loop) * 1000.0 / flight_s), vmax)
    extra = v * flight_s / 1000.0 - opt.length_km
    loops = max(1, int(math.floor(extra / loop + 1e-12)))
    return v, (loops, extra / (2.0 * math.pi * loops))


def _conflict_table(options, starts, targets):
    """``table[(i, a, j, b)]`` (``i < j``): nodes option ``a`` of UAV ``i`` shares with
    option ``b`` of UAV ``j``, a common start or target excepted."""
    node, uav, opt = [], [], []
    for i, opts in enumerate(options):
        for a, o in enumerate(opts):
            u = np.unique(o.nodes)
            node.append(u)
            uav.append(np.full(len(u), i))
            opt.append(np.full(len(u), a))
    table: dict[tuple[int, int, int, int], int] = defaultdict(int)
    if not node:
        return table
    node, uav, opt = np.concatenate(node), np.concatenate(uav), np.concatenate(opt)
    order = np.lexsort((opt, uav, node))
    node, uav, opt = node[order], uav[order], opt[order]
    # only nodes used by two UAVs or more matter
    first = np.concatenate([[True], node[1:] != node[:-1]])
    group = np.cumsum(first) - 1
    lo_uav = np.minimum.reduceat(uav, np.flatnonzero(first))
    hi_uav = np.maximum.reduceat(uav, np.flatnonzero(first))
    busy = (lo_uav != hi_uav)[group]
    starts_, targets_ = np.asarray(starts), np.asarray(targets)
    idx = np.flatnonzero(busy)
    cuts = np.flatnonzero(np.diff(group[idx])) + 1
    for at in np.split(idx, cuts) if len(idx) else []:
        n = int(node[at[0]])
        who = list(zip(uav[at].tolist(), opt[at].tolist(), strict=True))
        for x in range(len(who)):
            i, a = who[x]
            for y in range(x + 1, len(who)):
                j, b = who[y]
                if i == j:
                    continue
                if (starts_[i] == starts_[j] == n) or (targets_[i] == targets_[j] == n):
                    continue
                table[(i, a, j, b)] += 1
    return table


def _search(reach, base_cost, hold_cost, table, t0, earliest: bool, seeds=(),
            budget: int | None = None, conflict_cost: float = math.inf):
    """One option per UAV minimising (shared nodes, arrival time, cost) lexicographically
    (``earliest``), or (cost + ``conflict_cost`` per shared node, arrival time).

    ``reach[i][a]`` lists the intervals in which option ``a`` of UAV ``i`` can arrive,
    ``base_cost[i][a]`` its cost without holding loops and ``hold_cost(i, a, t)`` its cost
    when arriving at ``t``; ``t0`` is the earliest time every UAV can make. The best of a
    greedy choice at ``t0`` and the given ``seeds`` (whole assignments) starts a
    depth-first branch and bound of at most ``budget`` steps.
    """
    n = len(reach)
    budget = budget or (20_000 if n <= 12 else 4_000)
    # earlier[i][a]: (j, b, shared) for the options of UAVs j < i that option a meets
    earlier = [[[] for _ in r] for r in reach]
    for (i, a, j, b), k in table.items():
        lo, hi = ((i, a), (j, b)) if i < j else ((j, b), (i, a))
        earlier[hi[0]][hi[1]].append((lo[0], lo[1], k))

    def added(i, a, chosen):
        return sum(k for j, b, k in earlier[i][a] if chosen[j] == b)

    def fits(i, a, t):
        return any(_contains(w, t) for w in reach[i][a])

    chosen: list[int] = []
    conf = 0
    for i in range(n):
        a = min((a for a in range(len(reach[i])) if fits(i, a, t0)),
                key=lambda a, i=i: (added(i, a, chosen), hold_cost(i, a, t0), a))
        conf += added(i, a, chosen)
        chosen.append(a)

    def key(conf, t, cost):
        if earliest:
            return (conf, t, cost)
        if math.isinf(conflict_cost):
            return (conf, cost, t)
        return (cost + conflict_cost * conf, t)

    best = [key(conf, t0, sum(hold_cost(i, a, t0) for i, a in enumerate(chosen))), t0,
            list(chosen)]
    for seed in seeds:
        if any(a is None or not 0 <= a < len(reach[i]) for i, a in enumerate(seed)):
            continue  # made before this UAV had candidates
        window = [(t0, math.inf)]
        for i, a in enumerate(seed):
            window = intersect(window, reach[i][a])
        if window:
            t = window[0][0]
            k = key(sum(added(i, a, seed) for i, a in enumerate(seed)), t,
                    sum(hold_cost(i, a, t) for i, a in enumerate(seed)))
            if k < best[0]:
                best[:] = [k, t, list(seed)]
    order = [sorted(range(len(reach[i])), key=lambda a, i=i: (base_cost[i][a], a))
             for i in range(n)]
    rest_min = [0.0] * (n + 1)
    for i in range(n - 1, -1, -1):
        rest_min[i] = rest_min[i + 1] + min(base_cost[i])
    steps = [0]
    stack: list[int] = []

    def dfs(i, conf, window, cost_lb):
        if steps[0] >= budget:
            return
        steps[0] += 1
        t_lo = window[0][0]
        if key(conf, t_lo, cost_lb + rest_min[i]) >= best[0]:
            return
        if i == n:
            k = key(conf, t_lo, sum(hold_cost(j, a, t_lo) for j, a in enumerate(stack)))
            if k < best[0]:
                best[:] = [k, t_lo, list(stack)]
            return
        for a in sorted(order[i], key=lambda a: added(i, a, stack)):
            w = intersect(window, reach[i][a])
            if not w:
                continue
            stack.append(a)
            dfs(i + 1, conf + added(i, a, stack), w, cost_lb + base_cost[i][a])
            stack.pop()

    dfs(0, 0, [(t0, math.inf)], 0.0)
    return best[2], best[1], best[0][0]


def decide(
    options: list[list[Option]],
    speeds_mps: list[tuple[float, float]],
    hold_radius_km: list[float],
    offsets_s: list[float],
    starts: list[int],
    targets: list[int],
    allow_hold: bool = True,
    fuel_weight: float = 0.25,
    eta: str = "cheapest",
    seeds: list[list[int]] = (),
    conflict_cost: float = math.inf,
) -> Decision:
    """Choose the team ETA ``T_a``, a candidate and a speed per UAV (Eqs. 4-8).

    A candidate fits a time ``T`` directly when ``T`` lies in its window, or, with
    ``allow_hold``, by flying whole holding loops (radius at least the UAV's minimum turn
    radius) before the path; a loop's length counts as fuel, ``fuel_weight`` per km.
    First of all the chosen paths share no mesh node except a common start or target
    (when no set manages that, the one with the fewest shared nodes is chosen and the
    pairs are named). Then, with ``eta="earliest"`` (the paper's rule), ``T_a`` is the
    earliest such time (``min S`` when a conflict-free set fits it) and each UAV takes its
    cheapest way to fit it; with ``eta="cheapest"`` (the default) the team's total cost
    comes first and ``T_a`` is the earliest time the cheapest set can make. Without
    holding loops an empty ``S`` gives ``"no_simultaneous_arrival"``. ``seeds`` are
    whole assignments (one option index per UAV) the search starts from. With a finite
    ``conflict_cost`` the ``cheapest`` rule weighs each shared node at that cost instead
    of avoiding shared nodes at any price.
    """
    n = len(options)
    live = [i for i in range(n) if options[i]]
    if len(live) < n:
        return _without_infeasible(live, options, speeds_mps, hold_radius_km, offsets_s,
                                   starts, targets, allow_hold, fuel_weight, eta, seeds)
    direct = [[_window(o, *speeds_mps[i], offsets_s[i]) for o in opts]
              for i, opts in enumerate(options)]
    windows = [union(w) for w in direct]
    common = _intersect_all(windows)
    reach = []
    for i, opts in enumerate(options):
        ways = []
        for a, o in enumerate(opts):
            w = [direct[i][a]]
            if allow_hold:
                w = union(w + [(_hold_from(o, speeds_mps[i][1], hold_radius_km[i],
                                           offsets_s[i]), math.inf)])
            ways.append(w)
        reach.append(ways)
    reachable = _intersect_all([union([w for ws in r for w in ws]) for r in reach])
    if not reachable:
        return _closest(options, speeds_mps, offsets_s, windows, common)

    def plan_at(i, a, t):
        """(speed, hold or None, cost) of option ``a`` of UAV ``i`` arriving at ``t``."""
        o = options[i][a]
        vmin, vmax = speeds_mps[i]
        flight = t - offsets_s[i]
        if _contains(direct[i][a], t):
            return min(max(o.length_km * 1000.0 / flight, vmin), vmax), None, o.cost
        v, loops = _hold_plan(o, vmin, vmax, hold_radius_km[i], flight)
        return v, loops, o.cost + fuel_weight * (v * flight / 1000.0 - o.length_km)

    table = _conflict_table(options, starts, targets)
    chosen, t, _ = _search(
        reach,
        [[o.cost for o in opts] for opts in options],
        lambda i, a, t: plan_at(i, a, t)[2],
        table,
        reachable[0][0],
        earliest=eta == "earliest",
        seeds=seeds,
        conflict_cost=conflict_cost,
    )
    speeds: list[float | None] = []
    holds: list[tuple[int, float] | None] = []
    for i, a in enumerate(chosen):
        v, hold, _ = plan_at(i, a, t)
        speeds.append(v)
        holds.append(hold)
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            k = table.get((i, chosen[i], j, chosen[j]), 0)
            if k:
                pairs.append((i, j, k))
    status = "hold" if any(holds) else "ok"
    return Decision(status, t, list(chosen), speeds, holds, windows, common, pairs)


def _without_infeasible(live, options, speeds_mps, hold_radius_km, offsets_s, starts, targets,
                        allow_hold, fuel_weight, eta, seeds) -> Decision:
    """Coordinate the UAVs that have candidates; the others get no choice."""
    n = len(options)
    if not live:
        return Decision("infeasible", None, [None] * n, [None] * n, [None] * n,
                        [[] for _ in range(n)], [])

    def pick(values):
        return [values[i] for i in live]

    sub = decide(pick(options), pick(speeds_mps), pick(hold_radius_km), pick(offsets_s),
                 pick(starts), pick(targets), allow_hold, fuel_weight, eta,
                 [pick(s) for s in seeds if all(s[i] is not None for i in live)])

    def spread(values, empty):
        out = [empty] * n
        for k, i in enumerate(live):
            out[i] = values[k]
        return out

    return Decision(sub.status, sub.eta_s, spread(sub.choice, None),
                    spread(sub.speed_mps, None), spread(sub.hold, None),
                    spread(sub.windows, []), sub.common,
                    [(live[i], live[j], k) for i, j, k in sub.conflicts])


def _closest(options, speeds_mps, offsets_s, windows, common) -> Decision:
    """No common arrival time: each UAV's cheapest candidate, timed to arrive as close
    together as their windows allow (``eta_s`` stays ``None``)."""
    chosen = [min(range(len(o)), key=lambda a, o=o: (o[a].cost, a)) for o in options]
    w = [_window(options[i][a], *speeds_mps[i], offsets_s[i]) for i, a in enumerate(chosen)]
    lo, hi = max(x[0] for x in w), min(x[1] for x in w)
    target = 0.5 * (lo + hi)
    speeds = []
    for i, a in enumerate(chosen):
        t = min(max(target, w[i][0]), w[i][1])
        speeds.append(options[i][a].length_km * 1000.0 / (t - offsets_s[i]))
    return Decision("no_simultaneous_arrival", None, chosen, speeds, [None] * len(options),
                    windows, common)


def _intersect_all(lists: list[list[Interval]]) -> list[Interval]:
    out = lists[0]
    for w in lists[1:]:
        out = intersect(out, w)
    return out


def _contains(w: Interval, t: float) -> bool:
    tol = 1e-9 * max(1.0, abs(t))
    return w[0] - tol <= t <= w[1] + tol


def team_conflicts(paths: list[np.ndarray], nx: int) -> tuple[int, int]:
    """Shared nodes and crossings summed over every pair of paths.

    A node counts once per pair of paths through it, except the first node shared by two
    paths that start there and the last one shared by two that end there (a common start
    or target). A crossing is a square whose two diagonals are flown by two paths.
    """
    owners, nodes, squares, slash = [], [], [], []
    for k, p in enumerate(paths):
        p = np.asarray(p, dtype=np.int64)
        if len(p) == 0:
            continue
        u = np.unique(p)
        nodes.append(u)
        owners.append(np.full(len(u), k))
        a, b = p[:-1], p[1:]
        dx, dy = b % nx - a % nx, b // nx - a // nx
        diag = (dx != 0) & (dy != 0)
        sq = np.minimum(a % nx, b % nx) + np.minimum(a // nx, b // nx) * nx
        key = np.unique(2 * sq[diag] + (dx[diag] * dy[diag] > 0))
        squares.append(key)
        slash.append(np.full(len(key), k))
    if not nodes:
        return 0, 0
    _, count = np.unique(np.concatenate(nodes), return_counts=True)
    shared = int((count * (count - 1) // 2).sum())
    for ends in ([p[0] for p in paths if len(p)], [p[-1] for p in paths if len(p)]):
        _, m = np.unique(np.asarray(ends), return_counts=True)
        shared -= int((m * (m - 1) // 2).sum())
    key = np.concatenate(squares)
    who = np.concatenate(slash)
    order = np.argsort(key, kind="stable")
    key, who = key[order], who[order]
    sq = key // 2
    cross = 0
    for s_id in np.unique(sq[1:][sq[1:] == sq[:-1]]):
        here = sq == s_id
        up = set(who[here & (key % 2 == 1)].tolist())
        down = set(who[here & (key % 2 == 0)].tolist())
        cross += sum(1 for i in up for j in down if i != j)
    return shared, cross


def shared_nodes(a: np.ndarray, b: np.ndarray) -> int:
    """Nodes two paths share, except a common start or a common target."""
    return team_conflicts([a, b], 1 << 30)[0]


def crossings(a: np.ndarray, b: np.ndarray, nx: int) -> int:
    """Places where two paths cross between nodes: diagonal steps over the same square."""
    return team_conflicts([a, b], nx)[1]
