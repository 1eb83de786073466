"""Slow, obvious twins of the numba kernels (the colonies', the exact searches', the
smoother's and its shortcuts', the separation check's), and a brute force.

Each twin follows the kernel's description, not its code: plain Python loops, sets for
visited nodes, lists for candidates, value iteration instead of a heap. Where the kernel
works in float32 (pheromone) or with a fixed order of float operations (the roulette
wheel), the twin does the same arithmetic, so the two must agree bit for bit.
"""

from __future__ import annotations

import heapq
import itertools
import math

import numpy as np

from uavplan.coordination import intersect  # tested on its own; the search is the twin

#: Move directions, counter-clockwise from east in 45-degree steps (model §1).
STEPS = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]

HEUR_PAPER, HEUR_COST_TO_GO = 0, 1
RULE_BELOW_MEAN, RULE_ITERATION_BEST, RULE_GLOBAL_BEST, RULE_ALL = 0, 1, 2, 3


def edge_cost(p, q, threats, threat_weight):
    """Eqs. 2-3 for the straight segment ``p -> q`` (km), written out from model §2.

    ``threats`` are ``((x, y), radius, grade)``. Returns ``(J, J_threat, samples inside)``.
    """
    length = math.dist(p, q)
    threat = 0.0
    inside = 0
    for (cx, cy), radius, grade in threats:
        for t in (0.1, 0.3, 0.5, 0.7, 0.9):
            x, y = p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])
            d = math.dist((x, y), (cx, cy)) / radius
            if d < 1:
                threat += grade / max(d, 1e-3) ** 4
                inside += 1
    threat *= length
    return threat_weight * threat + (1 - threat_weight) * length, threat, inside


def turn_ok(d_from: int, d_to: int, turn: int) -> bool:
    """Heading change of at most ``turn`` 45-degree steps; ``d_from < 0`` is free."""
    if d_from < 0:
        return True
    change = abs(d_to - d_from) % 8
    return min(change, 8 - change) <= turn


def step_dir(a: int, b: int, nx: int) -> int:
    """Direction index of the step between neighbouring nodes ``a -> b``."""
    return STEPS.index((b % nx - a % nx, b // nx - a // nx))


def _power(x: float, a: float) -> float:
    # the kernel multiplies out the small integer exponents; same roundings here
    if a == 0.0:
        return 1.0
    if a in (1.0, 2.0, 3.0):
        out = x
        for _ in range(int(a) - 1):
            out = out * x
        return out
    return x**a


M64 = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15


def mix64(z: int) -> int:
    """SplitMix64's output function on a 64-bit integer."""
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & M64
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & M64
    return z ^ (z >> 31)


def uniform(seed: int, c: int, a: int, k: int) -> float:
    """The ``k``-th draw in [0, 1) of ant ``a`` of colony ``c`` under iteration ``seed``:
    a SplitMix64 stream started at a key mixed from the three."""
    key = mix64(int(seed) ^ mix64(((c << 32) + a + GOLDEN) & M64))
    return (mix64((key + (k + 1) * GOLDEN) & M64) >> 11) / 2.0**53


def walk_colonies(neighbor, cost, nx, spacing, starts, heads, targets, heuristic, ctg,
                  ctg_slot, eps, tau_e, tau_p, n_uav, alpha, beta, turn, seed, n_ant,
                  max_steps):
    """Every colony's ants, one at a time (Eq. 11), colony ``c`` seeing
    ``tau_e[c] * (N - 1) / sum_{j != c} tau_p[j]`` (Eq. 10) when ``N > 1``; ant ``a``'s
    ``k``-th move drawn by ``uniform(seed, c, a, k)``, at most ``max_steps`` moves.

    Returns ``walks[c][a] = (nodes, cost)`` with ``cost = inf`` for a dead ant.
    """
    n_col = len(starts)
    walks = []
    for c in range(n_col):
        target = int(targets[c])
        tx, ty = (target % nx) * spacing, (target // nx) * spacing
        colony = []
        for a in range(n_ant):
            s, heading = int(starts[c]), int(heads[c])
            nodes, seen, total_cost, alive = [s], {s}, 0.0, True
            while s != target:
                k = len(nodes) - 1
                if k == max_steps:
                    alive = False
                    break
                moves = []  # (direction, value of the move for the cost-to-go heuristic)
                for d in range(8):
                    u = int(neighbor[s, d])
                    if u < 0 or u in seen or not turn_ok(heading, d, turn):
                        continue
                    value = float(cost[s, d]) + float(ctg[ctg_slot[c], u, d]) \
                        if heuristic == HEUR_COST_TO_GO else 0.0
                    if heuristic == HEUR_COST_TO_GO and value == math.inf:
                        continue
                    moves.append((d, value))
                if not moves:
                    alive = False
                    break
                best_value = min(v for _, v in moves)
                wheel, acc = [], 0.0
                for d, value in moves:
                    u = int(neighbor[s, d])
                    if heuristic == HEUR_COST_TO_GO:
                        eta = 1.0 / (value - best_value + eps)
                    else:
                        dist = float(np.hypot((u % nx) * spacing - tx, (u // nx) * spacing - ty))
                        eta = 1.0 / (max(float(cost[s, d]), 1e-12) * max(dist, 0.5 * spacing))
                    tau = float(tau_e[c, s, d])
                    if n_uav > 1:  # Eq. 10
                        others = 0.0
                        for j in range(n_col):
                            if j != c:
                                others += float(tau_p[j, u])
                        tau = tau * (n_uav - 1) / max(others, 1e-30)
                    acc += _power(tau, alpha) * _power(eta, beta)
                    wheel.append(acc)
                r = uniform(seed, c, a, k) * acc
                pick = next((i for i, w in enumerate(wheel) if w > r), len(moves) - 1)
                d = moves[pick][0]
                total_cost += float(cost[s, d])
                s, heading = int(neighbor[s, d]), d
                nodes.append(s)
                seen.add(s)
            colony.append((nodes, total_cost if alive else math.inf))
        walks.append(colony)
    return walks


def _deposit(te, tp, nodes, amount, nx):
    amount = np.float32(amount)
    for k, u in enumerate(nodes):
        tp[u] = np.float32(tp[u] + amount)
        if k + 1 < len(nodes):
            d = step_dir(u, nodes[k + 1], nx)
            te[u, d] = np.float32(te[u, d] + amount)


def update_pheromone(tau_e, tau_p, walks, best_paths, nx, rho, q, tau_min, tau_max, rule,
                     clamp):
    """Evaporation, deposit of ``Q / J`` (Eqs. 12-17) and the Max-Min clamp (Eq. 18).

    ``walks[c]`` are this iteration's ``(nodes, cost)`` per ant and ``best_paths[c]`` the
    colony's best ``(nodes, cost)`` so far (or ``None``). Returns new float32 arrays.
    """
    te = np.array(tau_e, dtype=np.float32)
    tp = np.array(tau_p, dtype=np.float32)
    keep = np.float32(1.0 - rho)
    for c in range(te.shape[0]):
        for i in range(te.shape[1]):
            tp[c, i] = np.float32(tp[c, i] * keep)
            for d in range(8):
                te[c, i, d] = np.float32(te[c, i, d] * keep)
        alive = [(nodes, j) for nodes, j in walks[c] if j < math.inf]
        if rule == RULE_GLOBAL_BEST:
            depositors = [best_paths[c]] if best_paths[c] is not None else []
        elif not alive:
            depositors = []
        elif rule == RULE_ITERATION_BEST:
            depositors = [min(alive, key=lambda w: w[1])]  # first of equals
        elif rule == RULE_BELOW_MEAN:
            mean = 0.0
            for _, j in alive:
                mean += j
            mean /= len(alive)
            depositors = [w for w in alive if w[1] <= mean]
        else:
            depositors = alive
        for nodes, j in depositors:
            _deposit(te[c], tp[c], nodes, q / max(j, 1e-12), nx)
        if clamp:
            lo, hi = np.float32(tau_min), np.float32(tau_max)
            te[c] = np.minimum(np.maximum(te[c], lo), hi)
            tp[c] = np.minimum(np.maximum(tp[c], lo), hi)
    return te, tp


def keep_candidates(kept, walks, n_keep):
    """Merge living ants into each colony's ``n_keep`` cheapest distinct paths.

    ``kept[c]`` is a list of ``(nodes, cost)``, cheapest first, a new path placed after
    the paths of equal cost already kept. Returns the new lists.
    """
    out = []
    for c, colony in enumerate(walks):
        paths = list(kept[c])
        for nodes, j in colony:
            if j == math.inf or any(p == nodes for p, _ in paths):
                continue
            pos = sum(1 for _, k in paths if k <= j)
            paths.insert(pos, (list(nodes), j))
            paths = paths[:n_keep]
        out.append(paths)
    return out


def cost_to_go(neighbor, cost, target, turn, blocked):
    """``ctg[u, a]``: least cost from ``u``, reached with heading ``a``, to ``target``.

    Value iteration of ``ctg[u, a] = min_d cost[u, d] + ctg[u + d, d]`` over the moves
    ``d`` the turning rule allows after ``a``; blocked nodes (not the target) get ``inf``.
    """
    n = neighbor.shape[0]
    ctg = [[math.inf] * 8 for _ in range(n)]
    ctg[target] = [0.0] * 8
    changed = True
    while changed:
        changed = False
        for u in range(n):
            if u == target or blocked[u]:
                continue
            for a in range(8):
                best = ctg[u][a]
                for d in range(8):
                    v = int(neighbor[u, d])
                    if v >= 0 and turn_ok(a, d, turn):
                        best = min(best, ctg[v][d] + float(cost[u, d]))
                if best < ctg[u][a]:
                    ctg[u][a] = best
                    changed = True
    return np.array(ctg)


def node_cost_to_go(neighbor, cost, target, blocked=None):
    """Least cost to ``target`` with neither the turning rule nor the no-revisit rule.

    Plain Dijkstra over nodes, never entering a blocked node: a lower bound of the cost
    of any flyable path.
    """
    dist = [math.inf] * neighbor.shape[0]
    dist[target] = 0.0
    heap = [(0.0, target)]
    while heap:
        g, v = heapq.heappop(heap)
        if g > dist[v]:
            continue
        for d in range(8):
            u = int(neighbor[v, (d + 4) % 8])  # u --d--> v
            if u < 0 or (blocked is not None and blocked[u]):
                continue
            if g + float(cost[u, d]) < dist[u]:
                dist[u] = g + float(cost[u, d])
                heapq.heappush(heap, (dist[u], u))
    return np.array(dist)


def can_reach(neighbor, cost, start, target, blocked):
    """Breadth-first search over finite-cost moves, blocked nodes (not the target) closed."""
    seen, frontier = {int(start)}, [int(start)]
    while frontier:
        v = frontier.pop()
        if v == target:
            return True
        for d in range(8):
            u = int(neighbor[v, d])
            if u >= 0 and u not in seen and cost[v, d] < math.inf \
                    and (not blocked[u] or u == target):
                seen.add(u)
                frontier.append(u)
    return False


def brute_force_optimum(neighbor, cost, start, head, target, turn, blocked=None):
    """Cheapest simple turn-constrained path, by depth-first search over all of them.

    The only pruning drops a partial path that cannot beat the best complete one even if
    the rest of the way were as cheap as the relaxed cost-to-go (no turning rule, no
    revisit rule): no optimum is lost. Returns ``(cost, nodes)`` or ``(inf, None)`` when
    the target cannot be reached.
    """
    bound = [b * (1.0 - 1e-9) for b in node_cost_to_go(neighbor, cost, target)]
    best = [math.inf, None]
    path = [int(start)]
    on_path = {int(start)}

    def dfs(s, heading, g):
        if s == target:
            if g < best[0]:
                best[:] = [g, list(path)]
            return
        for d in range(8):
            u = int(neighbor[s, d])
            if u < 0 or u in on_path or not turn_ok(heading, d, turn):
                continue
            if blocked is not None and blocked[u] and u != target:
                continue
            g_u = g + float(cost[s, d])
            if g_u + bound[u] >= best[0]:
                continue
            path.append(u)
            on_path.add(u)
            dfs(u, d, g_u)
            path.pop()
            on_path.remove(u)

    dfs(int(start), int(head), 0.0)
    return best[0], best[1]


def shared_nodes(a, b) -> int:
    """Nodes two paths share, a common start or a common target excepted (model §4)."""
    common = set(int(x) for x in a) & set(int(x) for x in b)
    if a[0] == b[0]:
        common.discard(int(a[0]))
    if a[-1] == b[-1]:
        common.discard(int(a[-1]))
    return len(common)


def path_cost(cost, nodes, nx) -> float:
    """Sum of the edge costs along ``nodes``, start to target."""
    total = 0.0
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        total += float(cost[a, step_dir(int(a), int(b), nx)])
    return total


def check_path(neighbor, nx, nodes, start, target, turn, head=-1):
    """Raise ``AssertionError`` unless ``nodes`` is a flyable path (model §1).

    Flyable: from ``start`` to ``target`` by 8-connected moves inside the region, each
    heading change (the first one from ``head``, if any) at most ``turn`` 45-degree
    steps, and no node visited twice.
    """
    nodes = [int(n) for n in nodes]
    assert nodes, "empty path"
    assert nodes[0] == start, f"path starts at {nodes[0]}, not {start}"
    assert nodes[-1] == target, f"path ends at {nodes[-1]}, not {target}"
    assert len(set(nodes)) == len(nodes), f"path revisits a node: {nodes}"
    heading = head
    for a, b in zip(nodes[:-1], nodes[1:], strict=True):
        step = (b % nx - a % nx, b // nx - a // nx)
        assert step in STEPS and neighbor[a, STEPS.index(step)] == b, f"{a}->{b} is no move"
        d = STEPS.index(step)
        assert turn_ok(heading, d, turn), f"turn {heading}->{d} at {a} exceeds {turn}"
        heading = d


def crossings(a, b, nx) -> int:
    """Squares of the mesh whose two diagonals are flown, one by each path."""
    def diagonals(path):
        out = set()
        for u, v in zip(path[:-1], path[1:], strict=True):
            (x0, y0), (x1, y1) = (int(u) % nx, int(u) // nx), (int(v) % nx, int(v) // nx)
            if x0 != x1 and y0 != y1:
                rising = (x1 - x0) * (y1 - y0) > 0
                out.add((min(x0, x1), min(y0, y1), rising))
        return out

    da, db = diagonals(a), diagonals(b)
    return sum(1 for x, y, rising in da if (x, y, not rising) in db)


# -- the coordination decider's search (uavplan.coordination._search) ------------------------


def contains(w, t):
    tol = 1e-9 * max(1.0, abs(t))
    return w[0] - tol <= t <= w[1] + tol


def conflict_table(options, starts, targets):
    """``table[(i, a, j, b)]`` (``i < j``): nodes option ``a`` of UAV ``i`` shares with
    option ``b`` of UAV ``j``, a common start or a common target excepted."""
    table = {}
    for i, j in itertools.combinations(range(len(options)), 2):
        for a, oa in enumerate(options[i]):
            for b, ob in enumerate(options[j]):
                common = set(oa.nodes.tolist()) & set(ob.nodes.tolist())
                if starts[i] == starts[j]:
                    common.discard(starts[i])
                if targets[i] == targets[j]:
                    common.discard(targets[i])
                if common:
                    table[(i, a, j, b)] = len(common)
    return table


def decider_search(reach, base_cost, hold_cost, table, t0, earliest: bool, seeds=(),
            budget: int | None = None, conflict_cost: float = math.inf, unflyable=None):
    """One option per UAV minimising (unflyable options, shared nodes, arrival time, cost)
    lexicographically (``earliest``), or (unflyable options, cost + ``conflict_cost`` per
    shared node, arrival time).

    ``reach[i][a]`` lists the intervals in which option ``a`` of UAV ``i`` can arrive,
    ``base_cost[i][a]`` its cost without holding loops, ``hold_cost(i, a, t)`` its cost
    when arriving at ``t`` and ``unflyable[i][a]`` whether it is not flyable (default:
    all are); ``t0`` is the earliest time every UAV can make. The best of a greedy choice
    at ``t0`` and the given ``seeds`` (whole assignments) starts a depth-first branch and
    bound of at most ``budget`` steps, trying each UAV's flyable options first, each group
    by cost and then by the nodes shared with the choices above.
    """
    n = len(reach)
    bad = unflyable or [[False] * len(r) for r in reach]
    budget = budget or (20_000 if n <= 12 else 4_000)
    # earlier[i][a]: (j, b, shared) for the options of UAVs j < i that option a meets
    earlier = [[[] for _ in r] for r in reach]
    for (i, a, j, b), k in table.items():
        lo, hi = ((i, a), (j, b)) if i < j else ((j, b), (i, a))
        earlier[hi[0]][hi[1]].append((lo[0], lo[1], k))

    def added(i, a, chosen):
        return sum(k for j, b, k in earlier[i][a] if chosen[j] == b)

    def fits(i, a, t):
        return any(contains(w, t) for w in reach[i][a])

    chosen: list[int] = []
    conf = 0
    for i in range(n):
        a = min((a for a in range(len(reach[i])) if fits(i, a, t0)),
                key=lambda a, i=i: (bad[i][a], added(i, a, chosen), hold_cost(i, a, t0), a))
        conf += added(i, a, chosen)
        chosen.append(a)

    def n_bad(choice):
        return sum(bad[i][a] for i, a in enumerate(choice))

    def key(unfit, conf, t, cost):
        if earliest:
            return (unfit, conf, t, cost)
        if math.isinf(conflict_cost):
            return (unfit, conf, cost, t)
        return (unfit, cost + conflict_cost * conf, t)

    best = [key(n_bad(chosen), conf, t0, sum(hold_cost(i, a, t0) for i, a in enumerate(chosen))),
            t0, list(chosen)]
    for seed in seeds:
        if any(a is None or not 0 <= a < len(reach[i]) for i, a in enumerate(seed)):
            continue  # made before this UAV had candidates
        window = [(t0, math.inf)]
        for i, a in enumerate(seed):
            window = intersect(window, reach[i][a])
        if window:
            t = window[0][0]
            k = key(n_bad(seed), sum(added(i, a, seed) for i, a in enumerate(seed)), t,
                    sum(hold_cost(i, a, t) for i, a in enumerate(seed)))
            if k < best[0]:
                best[:] = [k, t, list(seed)]
    order = [sorted(range(len(reach[i])), key=lambda a, i=i: (bad[i][a], base_cost[i][a], a))
             for i in range(n)]
    rest_min = [0.0] * (n + 1)
    for i in range(n - 1, -1, -1):
        rest_min[i] = rest_min[i + 1] + min(base_cost[i])
    steps = [0]
    stack: list[int] = []

    def dfs(i, unfit, conf, window, cost_lb):
        if steps[0] >= budget:
            return
        steps[0] += 1
        t_lo = window[0][0]
        if key(unfit, conf, t_lo, cost_lb + rest_min[i]) >= best[0]:
            return
        if i == n:
            k = key(unfit, conf, t_lo, sum(hold_cost(j, a, t_lo) for j, a in enumerate(stack)))
            if k < best[0]:
                best[:] = [k, t_lo, list(stack)]
            return
        for a in sorted(order[i], key=lambda a: (bad[i][a], added(i, a, stack))):
            w = intersect(window, reach[i][a])
            if not w:
                continue
            stack.append(a)
            dfs(i + 1, unfit + bad[i][a], conf + added(i, a, stack), w,
                cost_lb + base_cost[i][a])
            stack.pop()

    dfs(0, 0, 0, [(t0, math.inf)], 0.0)
    return best[2], best[1], best[0][1]


# -- the smoother (model §5): the same arithmetic in whole-array numpy, bit for bit -----------

LINE, ARC = 0, 1


def _cumulative(pieces: np.ndarray) -> np.ndarray:
    """Arc length at the start of each piece, then the total."""
    line = np.hypot(pieces[:, 3] - pieces[:, 1], pieces[:, 4] - pieces[:, 2])
    arc = pieces[:, 5] * np.abs(pieces[:, 6])
    return np.concatenate([[0.0], np.cumsum(np.where(pieces[:, 0] == ARC, arc, line))])


def merge_collinear(points) -> np.ndarray:
    """Drop repeated points and the interior points of straight runs (model §5)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    keep = np.concatenate([[True], np.any(np.abs(np.diff(pts, axis=0)) > 1e-12, axis=1)])
    pts = pts[keep]
    if len(pts) <= 2:
        return pts
    v = np.diff(pts, axis=0)
    cross = v[:-1, 0] * v[1:, 1] - v[:-1, 1] * v[1:, 0]
    dot = np.sum(v[:-1] * v[1:], axis=1)
    scale = np.hypot(*v[:-1].T) * np.hypot(*v[1:].T)
    straight = (np.abs(cross) <= 1e-9 * scale) & (dot > 0)
    return pts[np.concatenate([[True], ~straight, [True]])]


def smooth_pieces(points, min_radius_km: float, hold_loops: int = 0,
                  hold_radius_km: float = 0.0, hold_clockwise: bool = False):
    """``(pieces, cum_km)`` of ``uavplan.smoothing.smooth_path``, in numpy arrays: every
    corner filleted with an arc tangent to both segments, of radius ``min_radius_km``
    where the segments have room, shrunk in proportion where they do not; holding loops
    first, tangent to the first segment."""
    pts = merge_collinear(points)
    if len(pts) < 2:
        p = pts[0] if len(pts) else np.zeros(2)
        pieces = np.array([[LINE, p[0], p[1], p[0], p[1], 0.0, 0.0]])
        return pieces, _cumulative(pieces)
    seg = np.diff(pts, axis=0)
    seg_len = np.hypot(*seg.T)
    u = seg / seg_len[:, None]
    # signed turn at each interior vertex
    cross = u[:-1, 0] * u[1:, 1] - u[:-1, 1] * u[1:, 0]
    dot = np.sum(u[:-1] * u[1:], axis=1)
    theta = np.arctan2(cross, dot)
    half_tan = np.tan(np.minimum(np.abs(theta), np.pi - 1e-6) / 2.0)
    want = min_radius_km * half_tan  # tangent length each corner needs
    # demand on each segment from the corners at its ends
    demand = np.zeros(len(seg))
    demand[:-1] += want
    demand[1:] += want
    scale = np.minimum(1.0, seg_len / np.maximum(demand, 1e-300))
    tangent = want * np.minimum(scale[:-1], scale[1:])
    radius = tangent / half_tan

    # per corner: a line up to its first tangent point, then its arc; a last line to the end
    n = len(theta)
    pieces = np.zeros((2 * n + 1, 7))
    v = pts[1:-1]
    a = v - u[:-1] * tangent[:, None]
    b = v + u[1:] * tangent[:, None]
    side = np.where(theta > 0, 1.0, -1.0)
    c = a + (side * radius)[:, None] * np.stack([-u[:-1, 1], u[:-1, 0]], axis=1)
    line_from = np.concatenate([pts[:1], b])  # the start, then each arc's end
    pieces[0::2, 0] = LINE
    pieces[0::2, 1:3] = line_from
    pieces[0:-1:2, 3:5] = a
    pieces[-1, 3:5] = pts[-1]
    pieces[1::2, 0] = ARC
    pieces[1::2, 1:3] = a
    pieces[1::2, 3:5] = c
    pieces[1::2, 5] = radius
    pieces[1::2, 6] = theta
    if hold_loops > 0:
        x0, y0 = pts[0]
        left = -1.0 if hold_clockwise else 1.0  # the loop's centre: left of the first leg
        cx, cy = x0 - left * u[0, 1] * hold_radius_km, y0 + left * u[0, 0] * hold_radius_km
        loop = [ARC, x0, y0, cx, cy, hold_radius_km, left * 2.0 * np.pi * hold_loops]
        pieces = np.concatenate([[loop], pieces])
    return pieces, _cumulative(pieces)


# -- space-time separation: where each UAV is, from its trajectories, sampled densely ---------


def _leg_clock(leg):
    """Times and arc lengths at which a leg's speed changes, and its end: the arc length
    flown is the linear interpolation between them."""
    length = leg.trajectory.length_km
    speeds = np.atleast_1d(np.asarray(leg.speed_mps, dtype=float))
    starts = [0.0] if leg.speed_from_km is None else list(leg.speed_from_km)
    s_knots, t_knots = [0.0], [float(leg.t0_s)]
    for k, v in enumerate(speeds):
        end = min(starts[k + 1] if k + 1 < len(starts) else length, length)
        if end > s_knots[-1]:
            t_knots.append(t_knots[-1] + (end - s_knots[-1]) * 1000.0 / v)
            s_knots.append(end)
    return np.array(t_knots), np.array(s_knots)


def legs_positions(legs, t_s) -> np.ndarray:
    """Positions ``(n, 2)`` of a UAV flying ``legs`` (each until the next one's ``t0_s``) at
    times ``t_s``: its start before the first leg, NaN after the end of the last."""
    t = np.asarray(t_s, dtype=float)
    out = np.full((len(t), 2), np.nan)
    out[t < legs[0].t0_s] = legs[0].trajectory.at(0.0)
    for k, leg in enumerate(legs):
        t_knots, s_knots = _leg_clock(leg)
        until = legs[k + 1].t0_s if k + 1 < len(legs) else t_knots[-1]
        on = (t >= leg.t0_s) & ((t < until) if k + 1 < len(legs) else (t <= until))
        out[on] = leg.trajectory.at(np.interp(t[on], t_knots, s_knots))
    return out


def legs_boundaries(legs) -> np.ndarray:
    """The times of every piece end and speed change of ``legs`` (and their cuts)."""
    times = []
    for k, leg in enumerate(legs):
        t_knots, s_knots = _leg_clock(leg)
        t_piece = np.interp(leg.trajectory.cum_km, s_knots, t_knots)
        until = legs[k + 1].t0_s if k + 1 < len(legs) else np.inf
        times.extend(x for x in np.concatenate([t_knots, t_piece]) if x <= until)
    return np.unique(times)


def sampled_distances(legs_a, legs_b, step_s):
    """Times every ``step_s`` over the time both UAVs exist, with both UAVs' piece
    boundaries, and the two UAVs' positions and distance at each."""
    t_lo = min(legs_a[0].t0_s, legs_b[0].t0_s)
    t_hi = min(_leg_clock(legs_a[-1])[0][-1], _leg_clock(legs_b[-1])[0][-1])
    t = np.unique(np.concatenate([np.arange(t_lo, t_hi, step_s), [t_hi],
                                  legs_boundaries(legs_a), legs_boundaries(legs_b)]))
    t = t[(t >= t_lo) & (t <= t_hi)]
    pa, pb = legs_positions(legs_a, t), legs_positions(legs_b, t)
    return t, pa, pb, np.hypot(*(pa - pb).T)


def sampled_conflicts(legs_a, legs_b, separation_km, step_s, shared_tol_km=1e-6):
    """The pair's conflicts on dense samples, straight from the model: closer than the
    separation, unless both have not yet left the disc about the start they share, or
    both have entered the disc about the target they share for good. Returns the least
    non-exempt sampled distance and, per run of conflicting samples, ``(first time, last
    time, least distance, its time)``."""
    t, pa, pb, d = sampled_distances(legs_a, legs_b, step_s)
    exempt = np.zeros(len(t), dtype=bool)
    ends = []
    for legs, p in ((legs_a, pa), (legs_b, pb)):
        start = legs[0].trajectory.at(0.0)
        target = legs[-1].trajectory.at(legs[-1].trajectory.length_km)
        near_start = np.hypot(*(p - start).T) < separation_km
        near_target = np.hypot(*(p - target).T) < separation_km
        departing = np.logical_and.accumulate(near_start)  # never left since departure
        arriving = np.logical_and.accumulate(near_target[::-1])[::-1]  # inside from now on
        ends.append((start, target, departing, arriving))
    (sa, ta, dep_a, arr_a), (sb, tb, dep_b, arr_b) = ends
    if math.dist(sa, sb) <= shared_tol_km:
        exempt |= dep_a & dep_b
    if math.dist(ta, tb) <= shared_tol_km:
        exempt |= arr_a & arr_b
    free = ~exempt
    least = float(d[free].min()) if free.any() else None
    runs = []
    bad = free & (d < separation_km)
    k = 0
    while k < len(t):
        if not bad[k]:
            k += 1
            continue
        m = k
        while m + 1 < len(t) and bad[m + 1]:
            m += 1
        i = k + int(np.argmin(d[k : m + 1]))
        runs.append((float(t[k]), float(t[m]), float(d[i]), float(t[i])))
        k = m + 1
    return least, runs


# -- shortcuts (the any-angle trajectories): plain loops over everything ---------------

MARGIN_SHARE = 0.01  # uavplan.mesh.MARGIN_SHARE, written out


def seg_dist(p, a, b) -> float:
    """Distance from point ``p`` to the segment ``a -> b``."""
    ax, ay = a
    dx, dy = b[0] - ax, b[1] - ay
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0 else ((p[0] - ax) * dx + (p[1] - ay) * dy) / ll
    t = min(max(t, 0.0), 1.0)
    return math.hypot(p[0] - (ax + t * dx), p[1] - (ay + t * dy))


def segment_parts(p, q, threats, step_km, margin_km):
    """``(threat, inside_km, near_km, entered)`` of one segment: cut into ``ceil(L / step)``
    equal sub-segments, each with Eq. 2's five samples, every sub-segment against every
    threat (``((x, y), radius, grade)``); ``entered``: the threats it comes inside of."""
    length = math.dist(p, q)
    if length == 0:
        return 0.0, 0.0, 0.0, set()
    n = max(math.ceil(length / step_km * (1 - 1e-12)), 1)
    sub = length / n
    threat = inside = near = 0.0
    entered = set()
    for s in range(n):
        a = (p[0] + (q[0] - p[0]) * (s / n), p[1] + (q[1] - p[1]) * (s / n))
        b = (p[0] + (q[0] - p[0]) * ((s + 1) / n), p[1] + (q[1] - p[1]) * ((s + 1) / n))
        level = 0
        for k, ((cx, cy), radius, grade) in enumerate(threats):
            d = seg_dist((cx, cy), a, b)
            if d < radius:
                level = 2
                entered.add(k)
            elif d < radius + margin_km:
                level = max(level, 1)
            for t in (0.1, 0.3, 0.5, 0.7, 0.9):
                x = p[0] + (q[0] - p[0]) * ((s + t) / n)
                y = p[1] + (q[1] - p[1]) * ((s + t) / n)
                r = math.dist((x, y), (cx, cy)) / radius
                if r < 1:
                    threat += sub * grade / max(r, 1e-3) ** 4
        inside += sub if level == 2 else 0.0
        near += sub if level == 1 else 0.0
    return threat, inside, near, entered


def planning_cost(p, q, threats, weight, step_km, keep_out, margin_km) -> float:
    """Eq. 3 plus the keep-out term of one segment."""
    threat, inside, near, _ = segment_parts(p, q, threats, step_km, margin_km)
    return weight * threat + (1 - weight) * math.dist(p, q) \
        + keep_out * (inside + MARGIN_SHARE * near)


def flown_cost(points, threats, weight, step_km, keep_out, margin_km):
    """``(total, threat, fuel, keep_out)`` of a polyline, segment by segment."""
    threat = fuel = inside = near = 0.0
    for p, q in zip(points[:-1], points[1:], strict=True):
        th, ins, nr, _ = segment_parts(p, q, threats, step_km, margin_km)
        threat += th
        fuel += math.dist(p, q)
        inside += ins
        near += nr
    return (weight * threat + (1 - weight) * fuel, threat, fuel,
            keep_out * (inside + MARGIN_SHARE * near))


def arc_points(a, centre, radius, sweep, n=2000):
    """``n + 1`` points along the arc of ``centre`` from ``a`` by ``sweep``."""
    a0 = math.atan2(a[1] - centre[1], a[0] - centre[0])
    return [(centre[0] + radius * math.cos(a0 + sweep * k / n),
             centre[1] + radius * math.sin(a0 + sweep * k / n)) for k in range(n + 1)]


def corner_cuts(a, v, b, centre, radius, sweep, threat) -> bool:
    """Whether the fillet of corner ``a -> v -> b`` reaches a threat the corner keeps out of:
    some point of the arc inside it, or its centre between the corner and the arc."""
    (cx, cy), r_t, _ = threat
    if seg_dist((cx, cy), a, v) < r_t or seg_dist((cx, cy), v, b) < r_t:
        return False
    if min(math.dist(p, (cx, cy)) for p in arc_points(a, centre, radius, sweep)) < r_t:
        return True

    def side(p, q):
        return (q[0] - p[0]) * (cy - p[1]) - (q[1] - p[1]) * (cx - p[0])

    signs = [side(a, v), side(v, b), side(b, a)]
    in_triangle = all(x >= 0 for x in signs) or all(x <= 0 for x in signs)
    return in_triangle and math.dist((cx, cy), centre) > radius


def corner_fits(p, v, b, before_km, radius, threats):
    """``(fits, tangent)`` of an arc of ``radius`` at corner ``p -> v -> b``."""
    lin, lout = math.dist(p, v), math.dist(v, b)
    ui = ((v[0] - p[0]) / lin, (v[1] - p[1]) / lin)
    uo = ((b[0] - v[0]) / lout, (b[1] - v[1]) / lout)
    cross = ui[0] * uo[1] - ui[1] * uo[0]
    dot = ui[0] * uo[0] + ui[1] * uo[1]
    if abs(cross) <= 1e-9 and dot > 0:
        return True, 0.0
    theta = math.atan2(cross, dot)
    tangent = radius * math.tan(min(abs(theta), math.pi - 1e-6) / 2)
    if before_km + tangent > lin or tangent > lout:
        return False, tangent
    a = (v[0] - ui[0] * tangent, v[1] - ui[1] * tangent)
    e = (v[0] + uo[0] * tangent, v[1] + uo[1] * tangent)
    side = 1.0 if theta > 0 else -1.0
    centre = (a[0] - side * radius * ui[1], a[1] + side * radius * ui[0])
    return not any(corner_cuts(a, v, e, centre, radius, theta, t) for t in threats), tangent


def shortcut(points, threats, weight, step_km, keep_out, margin_km, radius, keep_first=False):
    """The waypoints kept (indices): from each kept waypoint, the farthest later one reachable
    by a segment that costs no more than the path between them (to 1e-12), enters no threat
    that stretch of path stays out of, and whose corner takes an arc of ``radius``; failing
    the corner, the farthest that meets the rest. Points are distinct in a row."""
    pts = [tuple(map(float, p)) for p in points]
    n = len(pts)
    if n < 3:
        return list(range(n))
    edges = [segment_parts(pts[e], pts[e + 1], threats, step_km, margin_km)
             for e in range(n - 1)]

    def run(i, j):
        cost = sum(weight * edges[e][0] + (1 - weight) * math.dist(pts[e], pts[e + 1])
                   + keep_out * (edges[e][1] + MARGIN_SHARE * edges[e][2]) for e in range(i, j))
        return cost, set().union(*(edges[e][3] for e in range(i, j)))

    kept, i, prev, before = [0], 0, None, 0.0
    if keep_first:
        hop = 1
        u = (pts[1][0] - pts[0][0], pts[1][1] - pts[0][1])
        while hop + 1 < n:
            w = (pts[hop + 1][0] - pts[0][0], pts[hop + 1][1] - pts[0][1])
            if abs(u[0] * w[1] - u[1] * w[0]) > 1e-9 * math.hypot(*u) * math.hypot(*w) \
                    or u[0] * w[0] + u[1] * w[1] <= 0:
                break
            hop += 1
        kept.append(hop)
        i, prev = hop, 0
    while i < n - 1:
        good = []  # (j, corner fits, tangent) of every segment allowed from i
        for j in range(i + 1, n):
            if pts[j] == pts[i]:
                continue
            budget, entered_run = run(i, j)
            _, _, _, entered = segment_parts(pts[i], pts[j], threats, step_km, margin_km)
            ok = j == i + 1 or (
                planning_cost(pts[i], pts[j], threats, weight, step_km, keep_out, margin_km)
                <= budget + 1e-12 * abs(budget) and entered <= entered_run)
            if ok:
                fits, t = (True, 0.0) if prev is None else corner_fits(
                    pts[prev], pts[i], pts[j], before, radius, threats)
                good.append((j, fits, t))
        fitting = [g for g in good if g[1]]
        j, _, t = max(fitting) if fitting else max(good)
        kept.append(j)
        prev, i, before = i, j, t
    return kept


def turn_envelope(traj, speed_of_s, step_km: float):
    """``(largest bank in degrees, smallest radius)`` measured on the trajectory's shape: the
    circle through each three consecutive points sampled every ``step_km`` or closer within
    each piece (straight stretches give none), at the speed ``speed_of_s(arc length)``."""
    best_bank, best_r = 0.0, math.inf
    for k in range(len(traj.pieces)):
        s0, s1 = traj.cum_km[k], traj.cum_km[k + 1]
        n = max(int(math.ceil((s1 - s0) / step_km)), 2)
        s = np.linspace(s0, s1, n + 1)
        pts = traj.at(s)
        for m in range(1, n):
            a, b, c = pts[m - 1], pts[m], pts[m + 1]
            area2 = abs((b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]))
            sides = math.dist(a, b) * math.dist(b, c) * math.dist(a, c)
            if sides == 0 or area2 <= 1e-9 * sides ** (2 / 3):
                continue
            r = sides / (2 * area2)  # circumradius: a b c / (4 area)
            v = speed_of_s(s[m])
            best_r = min(best_r, r)
            best_bank = max(best_bank, math.degrees(math.atan(v * v / (9.80665 * r * 1000))))
    return best_bank, (best_r if math.isfinite(best_r) else None)


# -- space-time deconfliction: occupancy, schedules in time, timed search ---------------------


def blocked_times(samples, px, py, radius, skip):
    """Times of the samples ``(t, x, y, owner)`` within ``radius`` of ``(px, py)`` whose
    owner is not skipped, sorted."""
    return sorted(t for t, x, y, o in samples
                  if math.hypot(x - px, y - py) < radius and not skip[int(o)])


def schedule_feasible(s_km, xy, vmin, vmax, t_dep, t_arr, samples, radius, half, skip_at):
    """Whether some schedule passes every knot at an unblocked time, with speeds between
    knots in bounds, from ``t_dep`` to ``t_arr``: the reachable times knot by knot, as a
    plain list of intervals."""
    reach = [(t_dep, t_dep)]
    n = len(s_km)
    for k in range(1, n):
        ds = (s_km[k] - s_km[k - 1]) * 1000.0
        rest = (s_km[-1] - s_km[k]) * 1000.0
        early = t_arr - rest / min(vmin[k:]) if k < n - 1 else t_arr
        late = t_arr - rest / max(vmax[k:]) if k < n - 1 else t_arr
        cand = []
        for a, b in reach:
            lo, hi = max(a + ds / vmax[k - 1], early), min(b + ds / vmin[k - 1], late)
            if lo <= hi + 1e-9:
                cand.append((lo, max(lo, hi)))
        blocked = [(t - half, t + half) for t in blocked_times(samples, *xy[k], radius,
                                                               skip_at[k])]
        free = []
        for a, b in cand:
            parts = [(a, b)]
            for x, y in blocked:
                parts = [q for lo, hi in parts
                         for q in ((lo, min(hi, x)), (max(lo, y), hi)) if q[0] < q[1]
                         or (q[0] == q[1] and not x < q[0] < y)]
            free += parts
        if not free:
            return False
        reach = free
    return any(a - 1e-9 <= t_arr <= b + 1e-9 for a, b in reach)


def timed_path_cost(neighbor, cost, step_km, nx, spacing, start, head, target, turn, t0_s,
                    s_per_km, samples, radius, half, edge_checks=4, loop_check=64):
    """The least cost of a path whose moves (checked at ``edge_checks`` points each, the
    last the node) are not blocked when flown, never stepping back onto one of the last
    ``loop_check`` nodes of the path (no exemptions): Dijkstra over (node, heading) states,
    plain Python, each state keeping the path of its least cost; ``inf`` when there is
    none."""
    best = {(start, head): 0.0}
    length = {(start, head): 0.0}
    trail = {(start, head): [start]}
    heap = [(0.0, start, head)]
    while heap:
        g, node, hd = heapq.heappop(heap)
        if g > best[(node, hd)]:
            continue
        if node == target:
            return g
        ox, oy = (node % nx) * spacing, (node // nx) * spacing
        for d in range(8):
            u = int(neighbor[node, d])
            if u < 0 or not turn_ok(hd, d, turn) or not cost[node, d] < math.inf:
                continue
            if u in trail[(node, hd)][-loop_check:]:
                continue
            ux, uy = (u % nx) * spacing, (u // nx) * spacing
            blocked = False
            for q in range(1, edge_checks + 1):
                f = q / edge_checks
                px, py = ox + f * (ux - ox), oy + f * (uy - oy)
                t = t0_s + (length[(node, hd)] + f * step_km[d]) * s_per_km
                if any(abs(ts - t) < half and math.hypot(x - px, y - py) < radius
                       for ts, x, y, _ in samples):
                    blocked = True
                    break
            if blocked:
                continue
            gu = g + cost[node, d]
            if gu < best.get((u, d), math.inf):
                best[(u, d)] = gu
                length[(u, d)] = length[(node, hd)] + step_km[d]
                trail[(u, d)] = trail[(node, hd)] + [u]
                heapq.heappush(heap, (gu, u, d))
    return math.inf


def trajectory_polyline(pieces, chords_per_radian: float = 8.0) -> np.ndarray:
    """A trajectory's lines as they are and its arcs as equal chords of at most
    ``1 / chords_per_radian`` of their radius, one piece at a time."""
    out = [np.asarray(pieces[0, 1:3], dtype=float)]
    for kind, x0, y0, a, b, r, sweep in pieces:
        if kind != ARC:
            out.append(np.array([a, b]))
            continue
        n = max(math.ceil(abs(sweep) * chords_per_radian), 1)
        start = math.atan2(y0 - b, x0 - a)
        for j in range(1, n + 1):
            ang = start + sweep * j / n
            out.append(np.array([a + r * math.cos(ang), b + r * math.sin(ang)]))
    return np.array(out)


def turn_screen(arcs, need, threats, rtol):
    """Per arc ``(kind, x0, y0, cx, cy, r, sweep)``: tighter than its least radius
    ``need``? and the threats ``(x, y, radius)`` within its tangent length of its corner
    (the point where the tangents at its two ends meet); none for a full loop."""
    tight, near = [], []
    for (_, x0, y0, cx, cy, r, sweep), least in zip(arcs, need, strict=True):
        tight.append(r < least * (1.0 - rtol))
        if abs(sweep) >= 2.0 * math.pi - 1e-9:
            near.append([False] * len(threats))
            continue
        start = math.atan2(y0 - cy, x0 - cx)
        end = start + sweep
        b = (cx + r * math.cos(end), cy + r * math.sin(end))
        # the tangents at a and b meet on the bisector, r / cos(sweep / 2) from the centre
        mid = start + sweep / 2.0
        corner = (cx + r / math.cos(sweep / 2.0) * math.cos(mid),
                  cy + r / math.cos(sweep / 2.0) * math.sin(mid))
        tangent = math.dist(corner, (x0, y0))
        assert math.isclose(tangent, math.dist(corner, b), rel_tol=1e-6, abs_tol=1e-9)
        near.append([math.dist(corner, (tx, ty)) < tr + tangent for tx, ty, tr in threats])
    return np.array(tight, dtype=bool), np.array(near, dtype=bool).reshape(len(arcs),
                                                                          len(threats))


def mesh_edges(mesh, threats):
    """``(threat_sum, near, threat_cost, penalty, cost)`` of ``mesh``'s edges with the threat
    discs ``threats``, in numpy, one threat after another over the nodes of its box (the
    mesh kernel does the same float operations node by node)."""
    from uavplan.mesh import DIRS
    from uavplan.threats import SAMPLE_T, density_at

    h, nx, ny = mesh.spacing_km, mesh.nx, mesh.ny
    total = np.zeros((mesh.n_nodes, 8))
    near = np.zeros((mesh.n_nodes, 8), dtype=np.int32)
    for t in threats:
        pad = t.radius_km + mesh.keep_out_margin_km + h * np.sqrt(2.0)
        i0 = max(int(np.floor((t.x_km - pad) / h)), 0)
        i1 = min(int(np.ceil((t.x_km + pad) / h)), nx - 1)
        j0 = max(int(np.floor((t.y_km - pad) / h)), 0)
        j1 = min(int(np.ceil((t.y_km + pad) / h)), ny - 1)
        if i0 > i1 or j0 > j1:
            continue
        ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
        nodes = (jj * nx + ii).ravel()
        px = (nodes % nx * h)[:, None, None]
        py = (nodes // nx * h)[:, None, None]
        xs = px + SAMPLE_T * (DIRS[:, 0] * h)[:, None]
        ys = py + SAMPLE_T * (DIRS[:, 1] * h)[:, None]
        dist = np.hypot(xs - t.x_km, ys - t.y_km)
        total[nodes] += t.grade * density_at(dist, t.radius_km).sum(axis=2)
        near[nodes] += (dist < t.radius_km + mesh.keep_out_margin_km).any(axis=2)
    valid = mesh.neighbor >= 0
    tc = mesh.step_km * total
    share = np.where(total > 0.0, 1.0, np.where(near > 0, 0.01, 0.0))
    penalty = share * mesh.keep_out_per_km * mesh.step_km
    f = mesh.threat_weight
    cost = f * tc + (1.0 - f) * mesh.step_km + penalty
    return (total, near, np.where(valid, tc, np.inf), penalty, np.where(valid, cost, np.inf))
