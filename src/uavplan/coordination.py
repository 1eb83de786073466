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
    """``table[(i, a, j, b)]``: nodes option ``a`` of UAV ``i`` shares with ``b`` of ``j``."""
    users = defaultdict(list)
    for i, opts in enumerate(options):
        for a, opt in enumerate(opts):
            for node in np.unique(opt.nodes):
                users[int(node)].append((i, a))
    table: dict[tuple[int, int, int, int], int] = defaultdict(int)
    for node, who in users.items():
        if len(who) < 2:
            continue
        for x in range(len(who)):
            i, a = who[x]
            for y in range(x + 1, len(who)):
                j, b = who[y]
                if i == j:
                    continue
                if (starts[i] == starts[j] == node) or (targets[i] == targets[j] == node):
                    continue
                table[(i, a, j, b)] += 1
    return table


def _select(fits: list[list[int]], options, table, budget: int = 20000):
    """Pick one fitting option per UAV, fewest shared nodes first, then least cost.

    Greedy first, then a bounded depth-first branch and bound over the choices.
    """
    n = len(fits)

    def added(i, a, chosen):
        total = 0
        for j in range(i):
            b = chosen[j]
            total += table.get((j, b, i, a), 0)
        return total

    order = [sorted(f, key=lambda a, i=i: options[i][a].cost) for i, f in enumerate(fits)]
    chosen: list[int] = []
    conf, cost = 0, 0.0
    for i in range(n):
        a = min(order[i], key=lambda a, i=i: (added(i, a, chosen), options[i][a].cost))
        conf += added(i, a, chosen)
        cost += options[i][a].cost
        chosen.append(a)
    best = [conf, cost, list(chosen)]
    if conf == 0 and all(chosen[i] == order[i][0] for i in range(n)):
        return best[2], 0
    rest_min = [0.0] * (n + 1)
    for i in range(n - 1, -1, -1):
        rest_min[i] = rest_min[i + 1] + options[i][order[i][0]].cost
    steps = [0]
    stack: list[int] = []

    def dfs(i, conf, cost):
        if steps[0] >= budget:
            return
        steps[0] += 1
        if (conf, cost + rest_min[i]) >= (best[0], best[1]):
            return
        if i == n:
            best[0], best[1], best[2] = conf, cost, list(stack)
            return
        for a in order[i]:
            stack.append(a)
            dfs(i + 1, conf + added(i, a, stack), cost + options[i][a].cost)
            stack.pop()

    dfs(0, 0, 0.0)
    return best[2], best[0]


def decide(
    options: list[list[Option]],
    speeds_mps: list[tuple[float, float]],
    hold_radius_km: list[float],
    offsets_s: list[float],
    starts: list[int],
    targets: list[int],
    allow_hold: bool = True,
    max_tries: int = 16,
) -> Decision:
    """Choose the team ETA ``T_a = min S`` (Eqs. 4-8), a candidate and a speed per UAV.

    Among the candidates whose window contains ``T_a`` the set sharing no mesh node
    (except a common start or target) and then of least total cost is chosen. If every
    such set shares nodes, the next times in ``S`` where another candidate's window opens
    are tried (up to ``max_tries``) before settling for ``T_a`` and naming the pairs.
    With ``S`` empty, UAVs that would arrive early fly holding loops (``status="hold"``)
    unless ``allow_hold`` is false, which gives ``"no_simultaneous_arrival"``.
    """
    n = len(options)
    windows = []
    for i, opts in enumerate(options):
        vmin, vmax = speeds_mps[i]
        windows.append(union(_window(o, vmin, vmax, offsets_s[i]) for o in opts))
    if any(not opts for opts in options):
        return Decision("infeasible", None, [None] * n, [None] * n, [None] * n, windows, [])
    common = windows[0]
    for w in windows[1:]:
        common = intersect(common, w)
    table = _conflict_table(options, starts, targets)

    def fitting(t, hold):
        fits = []
        for i, opts in enumerate(options):
            vmin, vmax = speeds_mps[i]
            ok = [a for a, o in enumerate(opts)
                  if _contains(_window(o, vmin, vmax, offsets_s[i]), t)]
            if hold and not ok:
                ok = [a for a, o in enumerate(opts)
                      if _hold_from(o, vmax, hold_radius_km[i], offsets_s[i]) <= t * (1 + 1e-12)]
            fits.append(ok)
        return fits

    status = "ok"
    if common:
        times = sorted({common[0][0]} | {
            lo for i, opts in enumerate(options) for o in opts
            for lo in [_window(o, *speeds_mps[i], offsets_s[i])[0]]
            if any(a <= lo <= b for a, b in common)
        })[:max_tries]
        hold = False
    elif allow_hold:
        status = "hold"
        reach = []
        for i, opts in enumerate(options):
            vmin, vmax = speeds_mps[i]
            late = min(_hold_from(o, vmax, hold_radius_km[i], offsets_s[i]) for o in opts)
            reach.append(union([*windows[i], (late, math.inf)]))
        hold_common = reach[0]
        for w in reach[1:]:
            hold_common = intersect(hold_common, w)
        times = [hold_common[0][0]]
        hold = True
    else:
        return Decision(
            "no_simultaneous_arrival", None, [None] * n, [None] * n, [None] * n, windows, []
        )

    first = None
    for t in times:
        fits = fitting(t, hold)
        chosen, conf = _select(fits, options, table)
        if first is None:
            first = (t, chosen, conf)
        if conf == 0:
            break
    else:
        t, chosen, conf = first
    speeds: list[float | None] = []
    holds: list[tuple[int, float] | None] = []
    for i, a in enumerate(chosen):
        o = options[i][a]
        vmin, vmax = speeds_mps[i]
        flight = t - offsets_s[i]
        if _contains(_window(o, vmin, vmax, offsets_s[i]), t):
            speeds.append(min(max(o.length_km * 1000.0 / flight, vmin), vmax))
            holds.append(None)
        else:
            v, loops = _hold_plan(o, vmin, vmax, hold_radius_km[i], flight)
            speeds.append(v)
            holds.append(loops)
    pairs = []
    for i in range(n):
        for j in range(i + 1, n):
            k = table.get((i, chosen[i], j, chosen[j]), 0)
            if k:
                pairs.append((i, j, k))
    return Decision(status, t, list(chosen), speeds, holds, windows, common, pairs)


def _contains(w: Interval, t: float) -> bool:
    tol = 1e-9 * max(1.0, abs(t))
    return w[0] - tol <= t <= w[1] + tol


def shared_nodes(a: np.ndarray, b: np.ndarray, exempt: set[int]) -> int:
    """Nodes two paths share, except the exempt ones (a common start or target)."""
    common = np.intersect1d(a, b)
    return int(sum(1 for x in common if int(x) not in exempt))


def crossings(a: np.ndarray, b: np.ndarray, nx: int) -> int:
    """Places where two paths cross between nodes: diagonal steps over the same square."""

    def diagonals(p):
        out = set()
        for u, v in zip(p[:-1], p[1:], strict=True):
            if u % nx != v % nx and u // nx != v // nx:
                out.add((min(u, v), max(u, v)))
        return out

    count = 0
    db = diagonals(b)
    for lo, hi in diagonals(a):
        # the other diagonal of the square spanned by lo and hi
        x0, y0, x1, y1 = lo % nx, lo // nx, hi % nx, hi // nx
        p, q = y0 * nx + x1, y1 * nx + x0
        if (min(p, q), max(p, q)) in db:
            count += 1
    return count
