"""Benchmark suites: every planner on the same scenarios and seeds, one row per (suite, planner).

``uavplan bench`` prints the rows; :func:`run_bench` returns them, and the targets met or
missed, without printing.

Planners
--------
All but the last are ``planner.algorithm`` values of a scenario (or
``plan_team(scenario, algorithm=...)``), the rest of the planner block as the scenario has
it (the paper's §4 parameters: 20 ants, 20 iterations).

``aco/space-time``
    The default planner: Max-Min ACO steered by the cost-to-go heuristic, then the
    space-time deconfliction, which keeps every pair ``separation_km`` apart at every
    instant (``algorithm: aco``, ``deconfliction: space-time``).
``aco/nodes``
    The same colonies with the node rule: no two paths share a mesh node, whenever they
    pass it (``deconfliction: nodes``), and the node conflict repair.
``aco/paper (no repair)``
    The paper's method as written: Max-Min ACO with Eq. 9's heuristic and no repair
    (``heuristic: paper, repair: false``), on the node rule.
``ant-system/paper (no repair)``
    The classic Ant System (``algorithm: ant-system``): every living ant deposits and the
    pheromone has no bounds; heuristic, Eq. 10 coupling and everything else as the row
    above, so the two differ only in the Max-Min rules.
``prioritized``
    UAVs planned optimally one after another, longest trip first
    (:func:`uavplan.exact.priority_order`), each avoiding the nodes of those before; no
    repair after it.
``exact``
    Each UAV's optimal path on its own, conflicts ignored, flown as every planner's paths
    are (shortcuts, turns at the radius of the speed): the reference team cost that every
    ``cost_ratio`` divides by, and the threat km that no separated plan needs to beat.
``aco-routing (no turn rule)``
    An external peer, the PyPI package ``aco-routing`` (the ``bench`` extra), run once
    per UAV on the same mesh graph: the nodes, the 8-connected edges and their planning
    costs (``Mesh.cost``), with the planner's ants, iterations, alpha, beta and rho. It
    knows no turning rule, so its paths are checked against it (``turn_violations``); it
    has no heuristic towards the target, so its ants may walk up to every node of the
    mesh (with uavplan's step cap none of them reaches a target). Its paths then go
    through uavplan's decider for the ETA. Skipped, with the reason, where it cannot
    be imported.

Suites
------
``paper``: the paper's scenario, seeds 1..10. ``random``: 30 random scenarios on the
paper's region (2-6 UAVs, 4-10 threats). ``crowded``: 10 scenarios of 8-12 UAVs whose
straight lines cross. ``large``: 10 UAVs on a 141 x 141 mesh, 20 on 201 x 201 and 50 on
301 x 301 (and 100 on 501 x 501 when ``large`` is asked for by name), with the threat
density of the random suite: how cost and time grow with the team; only the two
cost-to-go ACO rows, prioritized and exact (the Eq. 9 heuristic has no sense of the
target and its ants die out on such meshes); each run in a fresh process, whose peak RSS
(interpreter and numba included) is reported. ``threads``: the default
planner on the paper's scenario (seeds 1..5), 5 crowded scenarios and one map of 20 UAVs
on a 201 x 201 mesh, with 1 and 2 numba threads, timing the colonies alone
(:meth:`uavplan.aco.AntColonies.solve`) and the whole plan, twice: idle (the machine as
it is; the fastest of 15 solves and of 5 plans) and loaded (one CPU-bound background
process that the suite starts and ends; the median ones). Each round times every
scenario on 1 and then 2 threads. The machine's load average is kept with every run
(``load_1min_max``): other work on the cores makes threads look slower.

Rows
----
``plan_s_*`` is ``TeamPlan.plan_s`` (mesh built inside it), ``cost_ratio_*`` the team's
cost over the exact planner's of the same run (``inf`` when a UAV has no path),
``shared_nodes`` and ``crossings`` totals over the runs, ``eta_found`` the runs with an
ETA and a path for every UAV, and ``eta_s`` their median ETA. Separation, on the flown
trajectories at their timing (:mod:`uavplan.separation`, exemptions included):
``min_separation_km`` the closest approach of any pair in any run, ``pairs_below`` the
pairs closer than ``separation_km`` summed over the runs, ``runs_with_pairs`` the runs
with one; ``threat_km`` the length flown inside threats, summed over the runs.

The team cost is Eq. 3 on the flown trajectories (``sum(u.flown_cost.total)``: shortcuts,
arcs and holding loops, what the UAVs really fly), for the exact planner as for the
others, so that the ratio compares like with like. The exact planner's paths are optimal
on the mesh, each on its own; after shortcutting that is no longer a proven bound (another
mesh path may shortcut better), so a ratio can fall just below 1: read it as the cost
over that of the independent optima, flown the same way. (The mesh paths' own Eq. 3 costs
would keep the bound but measure paths no UAV flies.) The aco-routing peer's row is costed
on its mesh paths (``cs[0].cost``), as it was before the flown cost existed.
"""

from __future__ import annotations

import contextlib
import math
import os
import random
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from multiprocessing import get_context

import numba
import numpy as np

from .aco import AntColonies
from .aco.colony import cost_to_go_tables
from .candidates import make_candidate
from .coordination import Option, decide, team_conflicts
from .generate import crossing_scenario, random_scenario
from .mesh import Mesh, turn_steps
from .planning import plan_team
from .scenario import Scenario, builtin_scenario, parse_scenario

__all__ = [
    "SUITES",
    "DEFAULT_SUITES",
    "PLANNERS",
    "PEER",
    "Run",
    "Target",
    "BenchResult",
    "large_scenario",
    "mesh_graph",
    "turn_violations",
    "run_peer",
    "run_bench",
]

SUITES = ("paper", "random", "crowded", "large", "threads")
DEFAULT_SUITES = SUITES
#: Runs per suite unless ``seeds`` says otherwise.
DEFAULT_RUNS = {"paper": 10, "random": 30, "crowded": 10, "large": 1, "threads": 5}
#: (UAVs, mesh nodes per side); the last only when the large suite is asked for by name.
LARGE_CASES = ((10, 141), (20, 201), (50, 301), (100, 501))

DEFAULT = "aco/space-time"
NODES = "aco/nodes"
MMAS_PAPER = "aco/paper (no repair)"
AS_PAPER = "ant-system/paper (no repair)"
#: Row name and planner-block changes of uavplan's planners.
PLANNERS = {
    DEFAULT: {"algorithm": "aco"},
    NODES: {"algorithm": "aco", "deconfliction": "nodes"},
    MMAS_PAPER: {"algorithm": "aco", "heuristic": "paper", "repair": False,
                 "deconfliction": "nodes"},
    AS_PAPER: {"algorithm": "ant-system", "heuristic": "paper", "repair": False,
               "deconfliction": "nodes"},
    "prioritized": {"algorithm": "prioritized"},
    "exact": {"algorithm": "exact"},
}
LARGE_PLANNERS = (DEFAULT, NODES, "prioritized", "exact")
THREADS_PAPER = "threads paper"
THREADS_CROWDED = "threads crowded"
#: (UAVs, mesh nodes per side) of the threads suite's one larger map.
THREADS_LARGE_CASE = (20, 201)
THREADS_LARGE = "threads 20 UAVs 201x201"
THREADS_SUITES = (THREADS_PAPER, THREADS_CROWDED, THREADS_LARGE)
PEER = "aco-routing (no turn rule)"

#: Targets of the issue.
#: The default's median cost ratio, at most, per suite (the large ones by team size).
RATIO_TARGETS = {"paper": 1.005, "random": 1.02, "crowded": 1.04, 50: 1.05, 100: 1.08}
LARGE_TIME_MAX_S = 10.0
LARGE_RSS_MAX_MB = 2048.0
#: Least speed-ups 1 -> 2 threads, idle, of the threads suite: (group, what timed) -> x.
SPEEDUP_TARGETS = {(THREADS_CROWDED, "AntColonies.solve"): 1.6,
                   (THREADS_LARGE, "AntColonies.solve"): 1.6,
                   (THREADS_LARGE, "whole plan"): 1.4}
#: The most time a plan may take on 2 threads over 1 while the machine is loaded.
LOADED_RATIO_MAX = 1.25
#: Timed colony solves, and whole plans, per scenario, thread count and condition in the
#: threads suite.
SOLVE_ROUNDS = 15
PLAN_ROUNDS = 5


@dataclass(frozen=True)
class Run:
    """One planner on one scenario and seed."""

    scenario: str
    seed: int
    plan_s: float
    cost: float  # team Eq. 3 cost; inf when some UAV has no path
    shared_nodes: int
    crossings: int
    eta_s: float | None
    turn_violations: int
    threads: int
    peak_rss_mb: float | None = None
    solve_s: float | None = None
    min_separation_km: float | None = None
    pairs_below: int = 0  # pairs of UAVs closer than separation_km (not exempt)
    threat_km: float = 0.0  # flown inside threats
    load_1min: float = field(default_factory=lambda: os.getloadavg()[0])  # at the run's end


@dataclass(frozen=True)
class Target:
    """A target of the issue and whether this run met it (``None``: a measurement that is
    no target); ``text`` gives the numbers."""

    met: bool | None
    text: str


@dataclass
class BenchResult:
    """Rows (the JSON list), the runs behind each, notes (skips) and the targets."""

    rows: list[dict] = field(default_factory=list)
    runs: dict[tuple[str, str], list[Run]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    targets: list[Target] = field(default_factory=list)


# -- scenarios ---------------------------------------------------------------------------------


def with_planner(scenario: Scenario, **changes) -> Scenario:
    """The scenario with planner fields changed, validated again."""
    data = scenario.model_dump(mode="json")
    data["planner"].update(changes)
    return parse_scenario(data, scenario.name)


def large_scenario(seed: int, uavs: int, side_nodes: int) -> Scenario:
    """``uavs`` UAVs on a ``side_nodes`` x ``side_nodes`` mesh (1 km), threats as dense as
    the random suite's (4-10 per 60 x 70 km)."""
    side_km = float(side_nodes - 1)
    per_area = side_km * side_km / (60.0 * 70.0)
    return random_scenario(
        seed, width_km=side_km, height_km=side_km, uavs=uavs,
        threats=(round(4 * per_area), round(10 * per_area)),
        name=f"large-{uavs}uav-{side_nodes}-{seed}",
    )


def _suite_scenarios(suite: str, runs: int) -> list[tuple[Scenario, int]]:
    seeds = range(1, runs + 1)
    if suite == "paper":
        sc = builtin_scenario("paper_three_uav")
        return [(sc, s) for s in seeds]
    if suite == "random":
        return [(random_scenario(s, uavs=(2, 6), threats=(4, 10)), s) for s in seeds]
    return [(crossing_scenario(s), s) for s in seeds]


# -- measuring one run -------------------------------------------------------------------------


def turn_violations(nodes, nx: int, max_turn_deg: int) -> int:
    """Heading changes between consecutive moves of a node path above ``max_turn_deg``."""
    nodes = np.asarray(nodes, dtype=np.int64)
    if len(nodes) < 3:
        return 0
    dx, dy = np.diff(nodes % nx), np.diff(nodes // nx)
    heading = np.rint(np.arctan2(dy, dx) / (np.pi / 4)).astype(np.int64) % 8
    diff = np.diff(heading) % 8
    return int(np.count_nonzero(np.minimum(diff, 8 - diff) > turn_steps(max_turn_deg)))


def _nx(scenario: Scenario) -> int:
    return int(round(scenario.region.width_km / scenario.region.spacing_km)) + 1


def _run_of(plan, scenario: Scenario, **extra) -> Run:
    chosen = [u.chosen for u in plan.uavs]
    flown = [u.flown_cost for u in plan.uavs]
    nx = _nx(scenario)
    turn = scenario.planner.max_turn_deg
    return Run(
        scenario=scenario.name,
        seed=plan.seed,
        plan_s=plan.plan_s,
        cost=math.inf if None in chosen or None in flown
        else float(sum(f.total for f in flown)),
        shared_nodes=plan.shared_nodes,
        crossings=plan.crossings,
        eta_s=plan.eta_s,
        turn_violations=sum(turn_violations(c.nodes, nx, turn) for c in chosen if c),
        threads=numba.get_num_threads(),
        min_separation_km=plan.min_separation_km,
        pairs_below=len({tuple(v.uavs) for v in plan.violations}),
        threat_km=float(sum(f.inside_km for f in flown if f)),
        **extra,
    )


def _peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux


# -- the external peer -------------------------------------------------------------------------


def _peer_class():
    """aco-routing's ``ACO`` class and ``None``, or ``None`` and why it cannot be used."""
    try:
        from aco_routing import ACO
    except Exception as e:  # ImportError, or its own imports (networkx, matplotlib) failing
        return None, (f"{PEER} skipped: cannot import aco_routing ({type(e).__name__}: {e}); "
                      "install it with pip install 'uavplan[bench]'")
    return ACO, None


def mesh_graph(mesh: Mesh):
    """The mesh as a ``networkx.DiGraph`` for aco-routing: edge attribute ``cost`` is
    ``Mesh.cost``; node ``n`` is labelled ``n + 1``, because aco-routing takes a next node
    that is falsy (``0``) for "no move"."""
    import networkx as nx

    graph = nx.DiGraph()
    src, d = np.nonzero(np.isfinite(mesh.cost))
    dst = mesh.neighbor[src, d]
    graph.add_edges_from(
        (int(a) + 1, int(b) + 1, {"cost": float(c)})
        for a, b, c in zip(src, dst, mesh.cost[src, d], strict=True)
    )
    return graph


def _peer_pool() -> ProcessPoolExecutor:
    """A process of its own for aco-routing, which draws from the global :mod:`random`
    generator: seeding it there leaves the caller's generator alone."""
    return ProcessPoolExecutor(1, mp_context=get_context("spawn"))


def run_peer(scenario: Scenario, seed: int, pool: ProcessPoolExecutor | None = None) -> Run:
    """aco-routing per UAV on the scenario's mesh graph, then uavplan's decider.

    It runs in ``pool``'s process (by default a new one). Each UAV's search is seeded from
    ``seed`` and its index. A UAV whose search raises (aco-routing's solution ant found
    no path) has no path. Raises :class:`RuntimeError` where aco-routing cannot be
    imported.
    """
    if pool is None:
        with _peer_pool() as own:
            return own.submit(_peer_run, scenario, seed).result()
    return pool.submit(_peer_run, scenario, seed).result()


def _peer_run(scenario: Scenario, seed: int) -> Run:
    """:func:`run_peer`'s work, in the peer's own process."""
    aco_class, reason = _peer_class()
    if aco_class is None:
        raise RuntimeError(reason)
    t0 = time.perf_counter()
    p = scenario.planner
    mesh = Mesh.from_scenario(scenario)
    graph = mesh_graph(mesh)
    starts = [mesh.node_at(*u.start_km) for u in scenario.uavs]
    targets = [mesh.node_at(*u.target_km) for u in scenario.uavs]
    cands = []
    for k, (u, s, t) in enumerate(zip(scenario.uavs, starts, targets, strict=True)):
        random.seed(seed * 1_000_003 + k)
        colony = aco_class(graph, ant_max_steps=mesh.n_nodes - 1,
                           num_iterations=p.iterations, ant_random_spawn=False,
                           evaporation_rate=p.rho, alpha=p.alpha, beta=p.beta)
        try:
            path, _ = colony.find_shortest_path(s + 1, t + 1, num_ants=p.ants)
        except Exception:  # its "No path found" (and its roulette's edge case)
            cands.append([])
            continue
        nodes = np.asarray(path, dtype=np.int64) - 1
        cands.append([make_candidate(mesh, nodes, (u.start_km,), u.target_km,
                                     u.min_turn_radius_km)])
    decision = decide(
        [[Option(c.nodes, c.planning_cost, c.trajectory.length_km)
          for c in cs] for cs in cands],
        [tuple(u.speed_mps) for u in scenario.uavs],
        [u.min_turn_radius_km for u in scenario.uavs],
        [0.0] * len(starts), starts, targets,
        allow_hold=p.hold, fuel_weight=1.0 - mesh.threat_weight, eta=p.eta,
    )
    paths = [cs[0].nodes for cs in cands if cs]
    shared, cross = team_conflicts(paths, mesh.nx)
    return Run(
        scenario=scenario.name,
        seed=seed,
        plan_s=time.perf_counter() - t0,
        cost=float(sum(cs[0].cost for cs in cands)) if all(cands) else math.inf,
        shared_nodes=shared,
        crossings=cross,
        eta_s=decision.eta_s,
        turn_violations=sum(turn_violations(q, mesh.nx, p.max_turn_deg) for q in paths),
        threads=1,
    )


# -- suites ------------------------------------------------------------------------------------


def _small_suite(suite, items, peer, runs, tick) -> None:
    planners = list(PLANNERS)
    first = items[0][0]
    for name in planners:  # untimed: loads the numba cache
        plan_team(with_planner(first, **PLANNERS[name]), seed=items[0][1])
    for name in [*planners, *([PEER] if peer else [])]:
        runs[(suite, name)] = []
    with _peer_pool() if peer else contextlib.nullcontext() as pool:
        for sc, seed in items:
            for name in planners:
                variant = with_planner(sc, **PLANNERS[name])
                runs[(suite, name)].append(_run_of(plan_team(variant, seed=seed), variant))
                tick()
            if peer:
                runs[(suite, PEER)].append(run_peer(sc, seed, pool))
                tick()


def _large_child(uavs: int, side: int, seed: int, planner: str) -> Run:
    """One large run in a fresh process, so that its peak RSS is its own."""
    changes = PLANNERS[planner]
    plan_team(with_planner(random_scenario(seed), **changes))  # loads the numba cache
    sc = with_planner(large_scenario(seed, uavs, side), **changes)
    plan = plan_team(sc)
    return _run_of(plan, sc, peak_rss_mb=_peak_rss_mb())


def _large_suite(cases, n_runs, runs, notes, tick) -> None:
    ctx = get_context("spawn")
    for uavs, side in cases:
        suite = _large_name(uavs, side)
        for name in LARGE_PLANNERS:
            runs[(suite, name)] = []
        for seed in range(1, n_runs + 1):
            for name in LARGE_PLANNERS:
                try:
                    with ProcessPoolExecutor(1, mp_context=ctx) as pool:
                        run = pool.submit(_large_child, uavs, side, seed, name).result()
                except (BrokenProcessPool, MemoryError) as e:
                    notes.append(f"{suite}, {name}, seed {seed}: the planning process died "
                                 f"({type(e).__name__}: {e})")
                else:
                    runs[(suite, name)].append(run)
                tick()
    notes.append("large: only the default planner, prioritized and exact run there; the ACO "
                 "variants with the paper's heuristic (Eq. 9) are too slow on such meshes "
                 "(their ants have no sense of the target and mostly die out)")


def _solve_inputs(scenario: Scenario, mesh: Mesh):
    """The arguments :meth:`AntColonies.solve` gets from ``plan_team`` for this scenario."""
    starts = np.array([mesh.node_at(*u.start_km) for u in scenario.uavs], dtype=np.int64)
    targets = np.array([mesh.node_at(*u.target_km) for u in scenario.uavs], dtype=np.int64)
    heads = np.full(len(starts), -1, dtype=np.int64)
    return starts, heads, targets, *cost_to_go_tables(mesh, targets)


#: A busy loop that ends itself after ``sys.argv[1]`` seconds; it says "go" once running.
_BUSY_LOOP = """\
import sys, time
end = time.monotonic() + float(sys.argv[1])
print("go", flush=True)
while time.monotonic() < end:
    sum(range(10_000))
"""
#: The longest a loaded block's background process may run, should it outlive its block.
LOAD_LIMIT_S = 600.0


@contextlib.contextmanager
def cpu_load(limit_s: float = LOAD_LIMIT_S):
    """Run the block with one CPU-bound process in the background (the "loaded" runs).

    The process is running when the block starts and is ended when it exits, by an
    exception or Ctrl-C too; should this process die first, it ends itself after
    ``limit_s`` seconds. Yields its :class:`subprocess.Popen`.
    """
    proc = subprocess.Popen([sys.executable, "-c", _BUSY_LOOP, str(limit_s)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                            stderr=subprocess.DEVNULL)
    try:
        proc.stdout.readline()
        yield proc
    finally:
        proc.kill()
        proc.wait()
        proc.stdout.close()


CONDITIONS = ("idle", "loaded")


def _thread_label(n: int, condition: str) -> str:
    return f"{DEFAULT}, {n} thread{'s' if n > 1 else ''}, {condition}"


def _threads_suite(groups, runs, notes, tick) -> None:
    """Each (suite, items) group with 1 and 2 numba threads, idle and loaded; exact
    alongside (idle).

    Idle is the machine as it is; loaded runs with one CPU-bound background process
    (:func:`cpu_load`). In each condition a suite's colony solves are timed in
    :data:`SOLVE_ROUNDS` rounds and its whole plans in :data:`PLAN_ROUNDS`, each round
    timing every scenario on 1 and then 2 threads, so that both counts meet the same
    spells of the machine. A scenario keeps, per count, the fastest solve and plan when
    idle (what the code can do, other developers' work filtered out) and the median
    ones when loaded (what a user meets).
    """
    available = numba.config.NUMBA_NUM_THREADS
    counts = (1, 2) if available >= 2 else (1,)
    if available < 2:
        notes.append(f"threads: numba has {available} thread(s); no speed-up to measure")
    before = numba.get_num_threads()
    try:
        for condition in CONDITIONS:
            with cpu_load() if condition == "loaded" else contextlib.nullcontext():
                for suite, items in groups:
                    _time_threads(suite, items, counts, condition, runs, tick)
        numba.set_num_threads(before)
        for suite, items in groups:
            runs[(suite, "exact")] = []
            for sc, seed in items:
                exact = with_planner(sc, **PLANNERS["exact"])
                runs[(suite, "exact")].append(_run_of(plan_team(exact, seed=seed), exact))
    finally:
        numba.set_num_threads(before)


def _time_threads(suite, items, counts, condition, runs, tick) -> None:
    """One suite's colony solves and plans on each thread count, in rounds (see
    :func:`_threads_suite`)."""
    solvers = [_colony_solver(sc, seed) for sc, seed in items]
    solves = [{n: [] for n in counts} for _ in items]
    plans = [{n: [] for n in counts} for _ in items]
    for r in range(max(SOLVE_ROUNDS, PLAN_ROUNDS) + 1):  # round 0 warms up
        for n in counts:
            numba.set_num_threads(n)
            for k, (sc, seed) in enumerate(items):
                if r <= SOLVE_ROUNDS:
                    solves[k][n].append(solvers[k]())
                if r <= PLAN_ROUNDS:
                    plans[k][n].append(plan_team(sc, seed=seed))
    fastest = condition == "idle"
    for n in counts:
        numba.set_num_threads(n)  # the count _run_of records
        rs = runs[(suite, _thread_label(n, condition))] = []
        for (sc, _), solve, plan in zip(items, solves, plans, strict=True):
            chosen = _pick(plan[n][1:], fastest, key=lambda q: q.plan_s)
            rs.append(_run_of(chosen, sc, solve_s=_pick(solve[n][1:], fastest)))
            tick()


def _pick(xs, fastest: bool, key=None):
    """The smallest of ``xs`` (by ``key``), or the median (the lower one of an even count)."""
    xs = sorted(xs, key=key)
    return xs[0] if fastest else xs[(len(xs) - 1) // 2]


def _colony_solver(sc: Scenario, seed: int):
    """A function that solves the scenario's colonies once, cold, and returns the seconds."""
    mesh = Mesh.from_scenario(sc)
    starts, heads, targets, ctg, slot = _solve_inputs(sc, mesh)
    turn = turn_steps(sc.planner.max_turn_deg)

    def solve() -> float:
        colonies = AntColonies.from_planner(sc.planner)
        t0 = time.perf_counter()
        colonies.solve(mesh, starts, heads, targets, turn, np.random.default_rng(seed), ctg,
                       slot)
        return time.perf_counter() - t0

    return solve


# -- rows and targets --------------------------------------------------------------------------


def _median(xs):
    return statistics.median(xs) if xs else None


def _bounds(runs, suite) -> dict[tuple[str, int], float]:
    return {(r.scenario, r.seed): r.cost for r in runs.get((suite, "exact"), [])}


def _ratios(rs, bounds) -> list[float]:
    """Team cost over the exact one of the same run (``nan`` where there is none)."""
    out = []
    for r in rs:
        b = bounds.get((r.scenario, r.seed))
        out.append(r.cost / b if b and math.isfinite(b) else math.nan)
    return out


def _row(suite: str, planner: str, rs: list[Run], bounds) -> dict:
    ratios = [x for x in _ratios(rs, bounds) if not math.isnan(x)]
    # a team with a UAV left without a path has no ETA, whatever the others could do
    etas = [r.eta_s for r in rs if r.eta_s is not None and math.isfinite(r.cost)]
    rss = [r.peak_rss_mb for r in rs if r.peak_rss_mb is not None]
    solve = [r.solve_s for r in rs if r.solve_s is not None]
    return {
        "suite": suite,
        "planner": planner,
        "runs": len(rs),
        "plan_s_median": _median([r.plan_s for r in rs]),
        "plan_s_max": max((r.plan_s for r in rs), default=None),
        "cost_ratio_median": _median(ratios),
        "cost_ratio_worst": max(ratios, default=None),
        "shared_nodes": sum(r.shared_nodes for r in rs),
        "runs_with_shared_nodes": sum(r.shared_nodes > 0 for r in rs),
        "crossings": sum(r.crossings for r in rs),
        "eta_found": len(etas),
        "eta_s": _median(etas),
        "turn_violations": sum(r.turn_violations for r in rs),
        "min_separation_km": min((r.min_separation_km for r in rs
                                  if r.min_separation_km is not None), default=None),
        "pairs_below": sum(r.pairs_below for r in rs),
        "runs_with_pairs": sum(r.pairs_below > 0 for r in rs),
        "threat_km": sum(r.threat_km for r in rs),
        "failed_runs": sum(not math.isfinite(r.cost) for r in rs),
        "threads": max((r.threads for r in rs), default=None),
        "peak_rss_mb": max(rss, default=None),
        "solve_s_median": _median(solve),
        "load_1min_max": max((r.load_1min for r in rs), default=None),
    }


def _targets(runs: dict, rows: list[dict]) -> list[Target]:
    out = []
    by = {(r["suite"], r["planner"]): r for r in rows}
    for suite in ("paper", "random", "crowded"):
        d, pr, nd = (by.get((suite, k)) for k in (DEFAULT, "prioritized", NODES))
        if d is None or pr is None:
            continue
        out += _separation_targets(suite, by, RATIO_TARGETS[suite])
        dm, pm = d["cost_ratio_median"], pr["cost_ratio_median"]
        out.append(Target(dm <= pm, f"{suite}: default median cost ratio {dm:.4f} <= "
                                    f"prioritized {pm:.4f}"))
        if nd is not None:
            out.append(_node_rule_target(suite, runs))
        if suite == "paper" and nd is not None:
            nm = nd["cost_ratio_median"]
            out.append(Target(dm <= nm + 1e-9 and d["eta_s"] <= nd["eta_s"] + 1e-6,
                              f"paper: the default's plan is no worse than the node rule's: "
                              f"median cost ratio {dm:.4f} (nodes {nm:.4f}), ETA "
                              f"{d['eta_s']:.1f} s (nodes {nd['eta_s']:.1f} s)"))
    for suite in ("paper", "random", "crowded"):
        mm, ant = by.get((suite, MMAS_PAPER)), by.get((suite, AS_PAPER))
        if mm is None or ant is None:
            continue
        wins = sum(a.cost < b.cost for a, b in zip(runs[(suite, MMAS_PAPER)],
                                                    runs[(suite, AS_PAPER)], strict=True))
        out.append(Target(
            mm["cost_ratio_median"] < ant["cost_ratio_median"],
            f"{suite}: Max-Min (paper heuristic, no repair) median cost ratio "
            f"{mm['cost_ratio_median']:.4f} < ant-system's {ant['cost_ratio_median']:.4f} "
            f"(cheaper in {wins} of {mm['runs']} runs)"))
    for uavs, side in LARGE_CASES:
        suite = _large_name(uavs, side)
        if (suite, DEFAULT) not in runs:
            continue
        rs = runs[(suite, DEFAULT)]
        if not rs:
            out.append(Target(False, f"{suite}: the default planner did not finish"))
            continue
        if uavs in RATIO_TARGETS:
            out += _separation_targets(suite, by, RATIO_TARGETS[uavs])
        t, rss = max(r.plan_s for r in rs), max(r.peak_rss_mb for r in rs)
        text = f"{suite}: default planned in {t:.2f} s with peak RSS {rss:.0f} MiB"
        out.append(Target(t <= LARGE_TIME_MAX_S and rss <= LARGE_RSS_MAX_MB,
                          f"{text} (<= {LARGE_TIME_MAX_S} s, <= {LARGE_RSS_MAX_MB:.0f} MiB)")
                   if uavs >= 50 else Target(None, text))
    for suite in THREADS_SUITES:
        out += _thread_targets(runs, suite)
    return out


def _separation_targets(suite: str, by: dict, ratio_max: float) -> list[Target]:
    """The default's cost, its separation in every run, and its threat km against the
    exact planner's (which ignores the others: what separation adds is the difference)."""
    d, ex = by[(suite, DEFAULT)], by.get((suite, "exact"))
    dm = d["cost_ratio_median"]
    closest = d["min_separation_km"]
    out = [Target(dm is not None and dm <= ratio_max,
                  f"{suite}: default median cost ratio {_num(dm, '.4f')} <= {ratio_max}"),
           Target(d["runs_with_pairs"] == 0,
                  f"{suite}: default keeps every pair separated in every run "
                  f"({d['pairs_below']} pairs below the separation in "
                  f"{d['runs_with_pairs']} of {d['runs']} runs; closest approach "
                  f"{_num(closest, '.3f')} km)")]
    if ex is not None:
        out.append(Target(None, f"{suite}: threat km flown, default {d['threat_km']:.2f}, "
                                f"exact {ex['threat_km']:.2f} (separation adds "
                                f"{d['threat_km'] - ex['threat_km']:+.2f} km over "
                                f"{d['runs']} runs)"))
    return out


def _node_rule_target(suite: str, runs: dict) -> Target:
    """The node rule's promise: where prioritized shares no node, neither does ``aco/nodes``."""
    pairs = list(zip(runs[(suite, NODES)], runs[(suite, "prioritized")], strict=True))
    free = [(a, b) for a, b in pairs if b.shared_nodes == 0]
    bad = [a for a, b in free if a.shared_nodes > 0]
    names = ", ".join(f"{a.scenario}/seed {a.seed} ({a.shared_nodes})" for a in bad[:5])
    return Target(not bad, f"{suite}: {NODES} shares no node in the {len(free)} runs where "
                           f"prioritized shares none ({len(bad)} do"
                           f"{': ' + names if bad else ''})")


def _num(x, fmt: str) -> str:
    return "-" if x is None else format(x, fmt)


def _large_name(uavs: int, side: int) -> str:
    return f"large {uavs} UAVs {side}x{side}"


def _thread_targets(runs: dict, suite: str) -> list[Target]:
    """The threads suite's verdicts on one group of scenarios: speed-ups idle (targets in
    :data:`SPEEDUP_TARGETS`, the others measured), time on 2 threads over 1 loaded (the
    whole plan's at most :data:`LOADED_RATIO_MAX`, the colonies' measured)."""
    out = []
    for condition in CONDITIONS:
        one, two = (runs.get((suite, _thread_label(n, condition))) for n in (1, 2))
        if not one:
            continue
        if not two:
            out.append(Target(False, f"{suite}, {condition}: only one numba thread; not "
                                     "measured"))
            continue
        tail = (f"over {len(one)} scenario(s), load average up to "
                f"{max(r.load_1min for r in one + two):.1f}")
        for label, get in (("AntColonies.solve", lambda r: r.solve_s),
                           ("whole plan", lambda r: r.plan_s)):
            a, b = sum(map(get, one)), sum(map(get, two))
            if condition == "idle":
                text = (f"{suite}, idle: {label} speed-up 1 -> 2 threads {a / b:.2f}x, "
                        f"{a:.3f} s -> {b:.3f} s {tail}")
                least = SPEEDUP_TARGETS.get((suite, label))
                out.append(Target(None, text) if least is None else
                           Target(a / b >= least, f"{text}; target >= {least}x"))
                continue
            worst = max(get(y) / get(x) for x, y in zip(one, two, strict=True))
            text = (f"{suite}, loaded: {label} time 2 threads / 1 thread {b / a:.2f} "
                    f"({a:.3f} s -> {b:.3f} s, worst scenario {worst:.2f}) {tail}")
            out.append(Target(b / a <= LOADED_RATIO_MAX, f"{text}; target <= "
                                                         f"{LOADED_RATIO_MAX}")
                       if label == "whole plan" else Target(None, text))
    return out


def run_bench(
    suites=None,
    seeds: int | None = None,
    *,
    large_100: bool | None = None,
    peer: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> BenchResult:
    """Run the suites (default :data:`DEFAULT_SUITES`) and return rows, notes and targets.

    Parameters
    ----------
    suites
        Names from :data:`SUITES`.
    seeds
        Runs per suite (seeds or scenarios ``1..seeds``); default :data:`DEFAULT_RUNS`.
    large_100
        Include 100 UAVs on a 501 x 501 mesh; by default only when ``suites`` is given
        and names ``large``.
    peer
        Run aco-routing where it can be imported.
    progress
        Called with (runs done, runs in all) after each run.
    """
    chosen = tuple(DEFAULT_SUITES if suites is None else suites)
    for s in chosen:
        if s not in SUITES:
            raise ValueError(f"unknown suite {s!r}; one of {', '.join(SUITES)}")
    if large_100 is None:
        large_100 = suites is not None and "large" in chosen
    counts = {s: seeds or DEFAULT_RUNS[s] for s in chosen}
    result = BenchResult()
    with_peer = False
    if peer and {"paper", "random", "crowded"} & set(chosen):
        _, reason = _peer_class()
        with_peer = reason is None
        if reason:
            result.notes.append(reason)
    cases = LARGE_CASES if large_100 else LARGE_CASES[:-1]
    per_run = len(PLANNERS) + with_peer
    total = sum(
        counts[s] * (per_run if s in ("paper", "random", "crowded") else
                     len(cases) * len(LARGE_PLANNERS) if s == "large" else 8)
        + (4 if s == "threads" else 0)
        for s in chosen
    )
    done = [0]

    def tick():
        done[0] += 1
        if progress:
            progress(done[0], total)

    runs = result.runs
    for s in chosen:
        if s in ("paper", "random", "crowded"):
            _small_suite(s, _suite_scenarios(s, counts[s]), with_peer, runs, tick)
        elif s == "large":
            _large_suite(cases, counts[s], runs, result.notes, tick)
        else:
            groups = [(THREADS_PAPER, _suite_scenarios("paper", counts[s])),
                      (THREADS_CROWDED, _suite_scenarios("crowded", counts[s])),
                      (THREADS_LARGE, [(large_scenario(1, *THREADS_LARGE_CASE), 1)])]
            _threads_suite(groups, runs, result.notes, tick)
    for (suite, planner), rs in runs.items():
        if planner == "exact" and suite in THREADS_SUITES:
            continue
        result.rows.append(_row(suite, planner, rs, _bounds(runs, suite)))
    result.targets = _targets(runs, result.rows)
    return result

