"""The thin wiring of a team plan: mesh -> planner -> smoother -> coordination decider.

``plan_team`` is to uavplan what ``minimize`` is to pymoo: it builds nothing itself but
hands the scenario's pieces to the planner, the smoother and the decider, and wraps their
answers in a :class:`~uavplan.results.TeamPlan`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from . import exact
from .aco import AntColonies
from .aco import _kernels as K
from .aco.colony import threads_for
from .coordination import Option, decide, team_conflicts
from .mesh import MARGIN_SHARE, Mesh, turn_steps
from .results import Candidate, TeamPlan, UavPlan
from .scenario import Scenario, Uav
from .smoothing import smooth_path
from .threats import segment_near, segment_threat_cost

__all__ = ["Departure", "plan_team", "make_candidate", "min_separation_km"]


@dataclass(frozen=True)
class Departure:
    """Where and when a UAV's next plan begins.

    ``node`` is the mesh node the planner starts from and ``heading`` the direction of the
    move that reached it (-1: free). ``prefix_km`` are the points the UAV flies through
    before it reaches ``node`` (its exact start when that is not a node, or, when
    replanning, the point where it leaves its old trajectory and the old corners up to
    the divert node); ``offset_s`` is the mission time at which it is at the first of them.
    """

    node: int
    heading: int = -1
    prefix_km: tuple[tuple[float, float], ...] = ()
    offset_s: float = 0.0


def make_candidate(
    mesh: Mesh,
    nodes: np.ndarray,
    prefix_km,
    target_km: tuple[float, float],
    min_radius_km: float,
) -> Candidate:
    """Waypoints (prefix and exact target kept), length, cost (SPEC §2) and trajectory."""
    nodes = np.asarray(nodes, dtype=np.int64)
    node_pts = mesh.xy(nodes).astype(float)
    dirs = mesh.directions(nodes)
    edge_threat = mesh.threat_cost[nodes[:-1], dirs]
    threat = float(edge_threat.sum())
    length = float(mesh.step_km[dirs].sum())
    inside = float(mesh.step_km[dirs][edge_threat > 0].sum())
    penalty = float(mesh.penalty[nodes[:-1], dirs].sum())
    head = [np.asarray(q, dtype=float) for q in prefix_km]
    if head and np.all(np.abs(head[-1] - node_pts[0]) <= 1e-9):
        head.pop()
    pts = [*head, *node_pts]
    legs = list(zip(pts[: len(head)], pts[1 : len(head) + 1], strict=True))
    if np.any(np.abs(node_pts[-1] - target_km) > 1e-9):
        pts.append(np.asarray(target_km, dtype=float))
        legs.append((pts[-2], pts[-1]))
    if legs:
        p, q = np.array([a for a, _ in legs]), np.array([b for _, b in legs])
        leg_threat = segment_threat_cost(p, q, mesh.threats)
        leg_len = np.hypot(*(q - p).T)
        threat += float(leg_threat.sum())
        length += float(leg_len.sum())
        inside += float(leg_len[leg_threat > 0].sum())
        near = segment_near(p, q, mesh.threats, mesh.keep_out_margin_km)
        rate = np.where(leg_threat > 0, 1.0, np.where(near, MARGIN_SHARE, 0.0))
        penalty += float((rate * leg_len).sum()) * mesh.keep_out_per_km
    pts = np.array(pts)
    f = mesh.threat_weight
    return Candidate(
        nodes=nodes,
        waypoints_km=pts,
        length_km=length,
        cost=f * threat + (1 - f) * length,
        threat=threat,
        trajectory=smooth_path(pts, min_radius_km),
        inside_km=inside,
        penalty=penalty,
    )


def _node_paths(scenario, mesh, uavs, deps, targets, algorithm, seed, colonies, deadline):
    """Candidate node paths per UAV, convergence, dead ants and whether time ran out."""
    p = scenario.planner
    turn = turn_steps(p.max_turn_deg)
    starts = np.array([d.node for d in deps], dtype=np.int64)
    heads = np.array([d.heading for d in deps], dtype=np.int64)
    if algorithm in ("exact", "prioritized"):
        if algorithm == "exact":
            paths = exact.optimal_paths(mesh, starts, heads, targets, turn)
        else:
            paths = exact.prioritized(mesh, starts, heads, targets, turn)
        conv = {u.id: [_mesh_cost(mesh, q)] if len(q) else []
                for u, q in zip(uavs, paths, strict=True)}
        return [[q] if len(q) else [] for q in paths], conv, [0] * len(uavs), False
    if colonies is None:
        colonies = AntColonies.from_planner(p, max_min=algorithm != "ant-system")
    uniq, slot = np.unique(targets, return_inverse=True)
    ctg = None
    if colonies.heuristic == "cost-to-go":
        blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
        # a node's cost-to-go, the same whatever the heading (a view, not 8 copies)
        with threads_for(len(uniq) * mesh.n_nodes):
            h = K.node_cost_to_go_many(mesh.neighbor, mesh.cost, uniq.astype(np.int64), blocked)
        ctg = np.broadcast_to(h[:, :, None], (*h.shape, 8))
    # start == target after snapping: nothing to search
    trivial = starts == targets
    rng = np.random.default_rng(seed)
    results, timed_out = colonies.solve(
        mesh, starts, heads, targets, turn, rng, ctg, slot.astype(np.int64), deadline
    )
    cands = []
    for k, r in enumerate(results):
        cands.append([np.array([starts[k]])] if trivial[k] else r.candidates)
    conv = {u.id: r.convergence for u, r in zip(uavs, results, strict=True)}
    return cands, conv, [r.dead_ants for r in results], timed_out


def _offer(mesh, cands: list, path, departure, uav) -> tuple[int, bool]:
    """Add ``path`` to a UAV's candidates unless it is there; its index and whether new."""
    for k, c in enumerate(cands):
        if np.array_equal(path, c.nodes):
            return k, False
    cands.append(make_candidate(mesh, path, departure.prefix_km, uav.target_km,
                                uav.min_turn_radius_km))
    return len(cands) - 1, True


#: While nodes are still shared, the repair also offers the prioritized plans that put
#: each of the ``EXTRA_ORDERS`` UAVs sharing most first, and last, for teams of at most
#: ``EXTRA_ORDERS_UAVS`` UAVs (each plan is one exact search per UAV).
EXTRA_ORDERS = 4
EXTRA_ORDERS_UAVS = 12
#: Chords a holding circle is checked against the threats with.
HOLD_SAMPLES = 72


class _Occupancy:
    """The nodes of some paths, to ask whether another path shares one with them (a
    common first node or a common last node excepted, as in :func:`team_conflicts`)."""

    def __init__(self, n_nodes: int) -> None:
        self.through = np.zeros(n_nodes, dtype=np.int64)
        self.first = np.zeros(n_nodes, dtype=np.int64)
        self.last = np.zeros(n_nodes, dtype=np.int64)

    def add(self, nodes: np.ndarray) -> None:
        self.through[np.unique(nodes)] += 1
        self.first[nodes[0]] += 1
        self.last[nodes[-1]] += 1

    def meets(self, nodes: np.ndarray) -> bool:
        u = np.unique(nodes)
        shared = self.through[u] - (u == nodes[0]) * self.first[u] \
            - (u == nodes[-1]) * self.last[u]
        return bool((shared > 0).any())


def _reroute(mesh, i, choice, cands, departures, targets, turn) -> np.ndarray:
    """UAV ``i``'s best path avoiding the nodes the other UAVs have chosen."""
    blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    for j, a in enumerate(choice):
        if j != i and a is not None:
            blocked[cands[j][a].nodes] = True
    blocked[[departures[i].node, targets[i]]] = False
    return exact.optimal_path(mesh, departures[i].node, departures[i].heading, targets[i], turn,
                              blocked)


def _mesh_cost(mesh: Mesh, nodes: np.ndarray) -> float:
    return float(mesh.cost[nodes[:-1], mesh.directions(nodes)].sum())


def _held_trajectory(mesh: Mesh, waypoints_km, min_radius_km: float, loops: int,
                     radius_km: float) -> tuple:
    """The trajectory of a UAV that flies ``loops`` holding loops first, and which way
    round: counter-clockwise unless the clockwise circle crosses less threat (Eq. 2, the
    mesh's threats). Returns ``(trajectory, clockwise, threat of one loop)``."""
    best = None
    for clockwise in (False, True):
        traj = smooth_path(waypoints_km, min_radius_km, loops, radius_km, clockwise)
        pts = traj.at(np.linspace(0.0, 2.0 * np.pi * radius_km, HOLD_SAMPLES + 1))
        threat = float(segment_threat_cost(pts[:-1], pts[1:], mesh.threats).sum())
        if best is None or threat < best[2]:
            best = (traj, clockwise, threat)
    return best


def plan_team(
    scenario: Scenario,
    mesh: Mesh | None = None,
    *,
    seed: int | None = None,
    algorithm: str | None = None,
    uavs: list[Uav] | None = None,
    departures: list[Departure] | None = None,
    colonies: AntColonies | None = None,
    time_limit_s: float | None = None,
    allow_hold: bool | None = None,
) -> TeamPlan:
    """Plan the team: candidate paths, smoothing, then one ETA and a speed per UAV.

    Parameters
    ----------
    scenario
        The validated scenario; its ``planner`` block gives the defaults.
    mesh
        A prepared mesh (edge costs included); built from the scenario when omitted.
    seed, algorithm, time_limit_s
        Override the scenario's planner settings.
    uavs, departures
        Plan only these UAVs, from these departure states (replanning); by default all
        UAVs from their starts at time 0.
    colonies
        ACO colonies to reuse, pheromone included (warm start); fresh ones by default.
    allow_hold
        Whether holding loops may be used (default: the scenario's ``planner.hold``).
    """
    t0 = time.perf_counter()
    p = scenario.planner
    seed = p.seed if seed is None else seed
    algorithm = algorithm or p.algorithm
    limit = time_limit_s if time_limit_s is not None else p.time_limit_s
    deadline = t0 + limit if limit is not None else None
    mesh = mesh or Mesh.from_scenario(scenario)
    allow_hold = p.hold if allow_hold is None else allow_hold
    uavs = list(scenario.uavs) if uavs is None else list(uavs)
    if departures is None:
        departures = [Departure(mesh.node_at(*u.start_km), -1, (u.start_km,)) for u in uavs]
    targets = np.array([mesh.node_at(*u.target_km) for u in uavs], dtype=np.int64)

    node_paths, convergence, dead, timed_out = _node_paths(
        scenario, mesh, uavs, departures, targets, algorithm, seed, colonies, deadline
    )
    cands = [
        [make_candidate(mesh, q, d.prefix_km, u.target_km, u.min_turn_radius_km) for q in qs]
        for u, d, qs in zip(uavs, departures, node_paths, strict=True)
    ]
    seeds: list[list[int]] = []

    def late() -> bool:
        return deadline is not None and time.perf_counter() > deadline

    def decide_now():
        return decide(
            [[Option(c.nodes, c.planning_cost, c.trajectory.length_km)
              for c in cs] for cs in cands],
            [tuple(u.speed_mps) for u in uavs],
            [u.min_turn_radius_km for u in uavs],
            [d.offset_s for d in departures],
            [int(d.node) for d in departures],
            [int(t) for t in targets],
            allow_hold=allow_hold,
            fuel_weight=1.0 - mesh.threat_weight,
            eta=p.eta,
            seeds=seeds,
            conflict_cost=p.conflict_cost,
        )

    repair = p.repair and algorithm in ("aco", "ant-system")
    turn = turn_steps(p.max_turn_deg)
    notes = []
    for i in range(len(uavs) if repair else 0):
        if not cands[i]:
            # every ant of this colony died: the exact path stands in for them
            path = exact.optimal_path(mesh, departures[i].node, departures[i].heading,
                                      targets[i], turn)
            if len(path):
                _offer(mesh, cands[i], path, departures[i], uavs[i])
                notes.append(f"{uavs[i].id}: no ant reached the target; the exact path is used")
    decision = decide_now()
    order = exact.priority_order(mesh, [d.node for d in departures], targets)
    conflicted = bool(decision.conflicts)
    for _ in range(min(len(uavs), 3) if repair else 0):
        if not decision.conflicts or decision.eta_s is None or late():
            break
        # prioritized repair: in priority order, reroute each UAV that shares nodes with a
        # higher-priority one around the paths chosen so far
        choice = list(decision.choice)
        added = False
        above = _Occupancy(mesh.n_nodes)
        for i in order:
            if choice[i] is None:
                continue
            if above.meets(cands[i][choice[i]].nodes):
                path = _reroute(mesh, i, choice, cands, departures, targets, turn)
                if len(path):
                    k, new = _offer(mesh, cands[i], path, departures[i], uavs[i])
                    choice[i] = k
                    added |= new
            above.add(cands[i][choice[i]].nodes)
        if not added:
            break
        seeds.append(choice)
        decision = decide_now()
    if repair and conflicted and not late():
        # the prioritized plan is one more candidate per UAV, and where nodes are still
        # shared, so are prioritized plans in other orders
        heads = [d.heading for d in departures]
        starts = [d.node for d in departures]

        def offer_prioritized(paths):
            seeds.append([_offer(mesh, cands[i], q, departures[i], uavs[i])[0]
                          if len(q) else None for i, q in enumerate(paths)])

        offer_prioritized(exact.prioritized(mesh, starts, heads, targets, turn, order))
        decision = decide_now()
        if decision.conflicts and len(uavs) <= EXTRA_ORDERS_UAVS:
            shared = np.zeros(len(uavs))
            for i, j, k in decision.conflicts:
                shared[[i, j]] += k
            orders = []
            for f in np.argsort(-shared, kind="stable")[:min(EXTRA_ORDERS, (shared > 0).sum())]:
                rest = [k for k in order if k != f]
                orders += [[int(f), *rest], [*rest, int(f)]]
            for paths in exact.prioritized_orders(mesh, starts, heads, targets, turn, orders,
                                                  late):
                if paths is not None:
                    offer_prioritized(paths)
            decision = decide_now()

    plans = []
    for i, u in enumerate(uavs):
        a = decision.choice[i]
        status = decision.status
        chosen = cands[i][a] if a is not None else (cands[i][0] if cands[i] else None)
        if not cands[i]:
            status = "infeasible"
        elif status == "hold" and decision.hold[i] is None:
            status = "ok"
        elif timed_out and status == "ok":
            status = "timeout"
        traj = None
        hold = None
        if chosen is not None:
            traj = chosen.trajectory
            if decision.hold[i] is not None:
                loops, radius = decision.hold[i]
                traj, clockwise, threat = _held_trajectory(
                    mesh, chosen.waypoints_km, u.min_turn_radius_km, loops, radius)
                if threat > 0:
                    notes.append(f"{u.id}: its holding loop passes through a threat either "
                                 "way round")
                hold = (loops, radius, clockwise)
        plans.append(
            UavPlan(
                id=u.id,
                status=status,
                chosen=chosen,
                candidates=tuple(cands[i]),
                speed_mps=decision.speed_mps[i],
                arrival_s=decision.eta_s if decision.eta_s is not None or traj is None
                or not decision.speed_mps[i]
                else departures[i].offset_s + traj.length_km * 1000.0 / decision.speed_mps[i],
                departure_s=departures[i].offset_s,
                trajectory=traj,
                hold=hold,
                windows_s=decision.windows[i],
                start_heading=departures[i].heading,
                speed_range_mps=tuple(u.speed_mps),
                dead_ants=dead[i],
            )
        )

    shared, cross = team_conflicts([u.chosen.nodes for u in plans if u.chosen], mesh.nx)
    team_status = decision.status
    if team_status == "hold":
        team_status = "ok"
    if any(u.status == "infeasible" for u in plans):
        team_status = "infeasible"
    if timed_out and team_status == "ok":
        team_status = "timeout"
    if decision.status == "hold":
        held = [u.id for u in plans if u.hold]
        notes.append(f"no common arrival window: {', '.join(held)} fly holding loops")
    for u in plans:
        if u.chosen is not None and u.chosen.inside_km > 0:
            notes.append(f"{u.id} cannot keep out of every threat: {u.chosen.inside_km:.1f} km "
                         "of its path is inside one")
        if u.status == "infeasible":
            notes.append(f"{u.id} has no path to its target")
    return TeamPlan(
        scenario=scenario.name,
        planner=_planner_name(algorithm, p.heuristic),
        planner_status="timeout" if timed_out else (
            "exact" if algorithm == "exact" else "approximate"),
        seed=int(seed),
        status=team_status,
        eta_s=decision.eta_s,
        uavs=tuple(plans),
        shared_nodes=shared,
        crossings=cross,
        min_separation_km=min_separation_km(plans) if decision.eta_s is not None else None,
        conflict_pairs=[(uavs[i].id, uavs[j].id, k) for i, j, k in decision.conflicts],
        common_windows_s=decision.common,
        convergence=convergence,
        plan_s=time.perf_counter() - t0,
        threat_weight=mesh.threat_weight,
        notes=notes,
        scenario_data=scenario.model_dump(mode="json"),
    )


def _planner_name(algorithm: str, heuristic: str) -> str:
    return f"aco/{heuristic}" if algorithm == "aco" else algorithm


def min_separation_km(plans: list[UavPlan], step_s: float = 0.5) -> float | None:
    """Closest approach of any two UAVs flying their plans, sampled every ``step_s``."""
    flying = [u for u in plans if u.trajectory is not None and u.speed_mps and u.arrival_s]
    if len(flying) < 2:
        return None
    t_end = max(u.arrival_s for u in flying)
    t_start = min(u.departure_s for u in flying)
    t = np.arange(t_start, t_end + step_s, step_s)
    t[-1] = min(t[-1], t_end)
    pos = np.stack([u.trajectory.at(u.speed_mps * (t - u.departure_s) / 1000.0) for u in flying])
    best = np.inf
    for i in range(len(flying)):
        d = np.hypot(*(pos[i + 1:] - pos[i]).transpose(2, 0, 1))
        if d.size:
            best = min(best, float(d.min()))
    return best
