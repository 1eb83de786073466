"""Candidate paths: from a planner's mesh nodes to costed, flown candidates, per UAV.

A candidate keeps the UAV's exact start (or, replanning, the points it flies before its
departure node) and its exact target as its first and last waypoints, and is costed on
those waypoints with Eq. 3 and the planners' keep-out term (:mod:`uavplan.costing`). Its
flight (:class:`uavplan.flight.FlownPath`) is the polyline the UAV flies, shortcut when
``planner.shortcut`` is on, whose corners are filleted at the radius of the speed it is
flown at. The conflict repair adds candidates to the lists (:meth:`CandidateSets.offer`);
the decider chooses among them.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np

from . import _search as S
from .coordination import Option
from .costing import eq3, keep_out_share
from .flight import FlownPath, TurnLimit
from .mesh import Mesh
from .results import Candidate
from .smoothing import flown_cost, shortcut, smooth_path
from .threats import segment_near, segment_threat_cost

__all__ = ["make_candidate", "CandidateSets", "PARALLEL_NODES"]

#: The shortcuts of a plan's first candidates are taken on uavplan's threads when their
#: paths have this many nodes in all; below, waking the pool costs more than it saves
#: (medians of 7 per plan: crowded maps, about 2,000 nodes, 4-5 ms on one thread and
#: 6-7 ms on two; 10 UAVs, 5,500 nodes, 11 ms and 10-11 ms; 20 UAVs, 14,000 nodes,
#: 29-30 ms and 23-27 ms).
PARALLEL_NODES = 8_000


def make_candidate(
    mesh: Mesh,
    nodes: np.ndarray,
    prefix_km,
    target_km: tuple[float, float],
    turn: TurnLimit | float,
    shortcuts: bool = False,
    keep_first_leg: bool = False,
) -> Candidate:
    """Waypoints (prefix and exact target kept), length, cost (model §2) and flight.

    ``turn`` is the UAV's :class:`~uavplan.flight.TurnLimit`: the candidate's flight is
    then its waypoints, shortcut with ``shortcuts`` (the first leg kept with
    ``keep_first_leg``, for a UAV that already has a heading), and its ``trajectory`` the
    one flown at the top speed, whose corners take every radius a slower speed needs.
    With a bank limit ``fastest_flyable_mps`` is the top speed at which its turns can be
    flown (:meth:`~uavplan.flight.FlownPath.fastest_flyable_mps`); without one the radius
    is the smoother's setting, which shrinks where legs are short as it always has, and
    the candidate counts as flyable at any speed. With ``shortcuts`` the decider ranks the
    candidate by that trajectory's planning cost (:func:`uavplan.smoothing.flown_cost`).
    A plain radius (km) gives a candidate with no flight: its waypoints filleted at that
    radius, ranked by the mesh path's planning cost.
    """
    return _Waypoints.of(mesh, nodes, prefix_km, target_km).candidate(
        mesh, turn, shortcuts, keep_first_leg)


@dataclass(frozen=True)
class _Waypoints:
    """A mesh path's waypoints (its prefix and exact target kept) and their Eq. 2-3 sums:
    the first half of :func:`make_candidate`."""

    nodes: np.ndarray
    pts: np.ndarray
    threat: float
    length: float
    inside: float
    penalty: float

    @classmethod
    def of(cls, mesh: Mesh, nodes, prefix_km, target_km) -> _Waypoints:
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
            rate = keep_out_share(leg_threat > 0, near)
            penalty += float((rate * leg_len).sum()) * mesh.keep_out_per_km
        return cls(nodes, np.array(pts), threat, length, inside, penalty)

    def candidate(self, mesh: Mesh, turn: TurnLimit | float, shortcuts: bool,
                  keep_first_leg: bool, kept: np.ndarray | None = None) -> Candidate:
        """The candidate flown on these waypoints (:func:`make_candidate`); ``kept`` are
        the waypoints the shortcut keeps (:func:`uavplan.smoothing.shortcut`) when the
        caller has them already."""
        flight, fastest, flown = None, math.inf, None
        if isinstance(turn, TurnLimit):
            if kept is None:
                flight = FlownPath.plan(self.pts, mesh, turn, shortcuts, keep_first_leg)
            else:
                flight = FlownPath(self.pts, kept, turn)
            traj = flight.top_trajectory
            if turn.speed_dependent:
                fastest = flight.fastest_flyable_mps(mesh.threats)
            if shortcuts:
                flown = flown_cost(traj, mesh).planning
        else:
            traj = smooth_path(self.pts, turn)
        return Candidate(
            nodes=self.nodes,
            waypoints_km=self.pts,
            length_km=self.length,
            cost=eq3(self.threat, self.length, mesh.threat_weight),
            threat=self.threat,
            trajectory=traj,
            inside_km=self.inside,
            penalty=self.penalty,
            flight=flight,
            fastest_flyable_mps=fastest,
            flown_planning_cost=flown,
        )


class CandidateSets:
    """Each UAV's candidates, in the order they were found (a planner's cheapest first,
    then what the repair offers).

    ``sets[i]`` is UAV ``i``'s list, made from the node paths ``paths[i]``.
    ``prefixes[i]`` are the points UAV ``i`` flies before its first node, ``targets_km[i]``
    its exact target, ``limits[i]`` its turn limit and ``headed[i]`` whether it already has
    a heading (its first leg is then kept); ``shortcuts`` is ``planner.shortcut``: what
    :func:`make_candidate` needs.
    """

    def __init__(self, mesh: Mesh, paths, prefixes, targets_km, limits, shortcuts: bool,
                 headed) -> None:
        self.mesh = mesh
        self.prefixes = list(prefixes)
        self.targets_km = list(targets_km)
        self.limits = list(limits)
        self.shortcuts = bool(shortcuts)
        self.headed = list(headed)
        jobs = [(i, _Waypoints.of(mesh, q, self.prefixes[i], self.targets_km[i]))
                for i, qs in enumerate(paths) for q in qs]
        # the shortcuts first, all at once: on the pool they are kernels that release the
        # GIL, where whole candidates were mostly Python waiting for it
        kept = S.on_threads(self._shortcut, jobs,
                            sum(len(w.nodes) for _, w in jobs) >= PARALLEL_NODES)
        self.sets: list[list[Candidate]] = [[] for _ in paths]
        for (i, w), k in zip(jobs, kept, strict=True):
            self.sets[i].append(w.candidate(mesh, self.limits[i], self.shortcuts,
                                            self.headed[i], k))

    def _shortcut(self, job: tuple[int, _Waypoints]) -> np.ndarray | None:
        """Which of the waypoints ``w`` UAV ``i``'s flight keeps (``job = (i, w)``,
        :func:`~uavplan.smoothing.shortcut`), or ``None`` when they are not shortcut."""
        i, w = job
        if not (self.shortcuts and isinstance(self.limits[i], TurnLimit)):
            return None
        return shortcut(w.pts, self.mesh, self.limits[i].planning_radius_km, self.headed[i])

    def _make(self, i: int, nodes, shortcuts: bool | None = None) -> Candidate:
        return make_candidate(self.mesh, nodes, self.prefixes[i], self.targets_km[i],
                              self.limits[i], self.shortcuts if shortcuts is None else shortcuts,
                              self.headed[i])

    def __len__(self) -> int:
        return len(self.sets)

    def __getitem__(self, i: int) -> list[Candidate]:
        return self.sets[i]

    def offer(self, i: int, nodes, shortcuts: bool | None = None) -> tuple[int, bool]:
        """Add the path ``nodes`` to UAV ``i``'s candidates unless it is there; its index
        and whether it is new. ``shortcuts=False`` flies it as it is (a detour around other
        UAVs that shortcuts could straighten back into them), ``True`` shortcut; a
        candidate of the same nodes flown the other way is then another candidate."""
        for k, c in enumerate(self.sets[i]):
            if np.array_equal(nodes, c.nodes) and (
                    shortcuts is None or (c.flown_planning_cost is not None) == shortcuts):
                return k, False
        self.sets[i].append(self._make(i, nodes, shortcuts))
        return len(self.sets[i]) - 1, True

    def fork(self) -> CandidateSets:
        """A copy whose lists grow apart from these (the candidates in them are shared)."""
        other = copy.copy(self)
        other.sets = [list(cs) for cs in self.sets]
        return other

    def options(self) -> list[list[Option]]:
        """The candidates as the decider sees them: nodes, the cost it ranks by, flown
        length, flight and the speeds it can be flown at."""
        return [[Option(c.nodes, c.ranking_cost, c.trajectory.length_km, c.flight,
                        c.fastest_flyable_mps) for c in cs] for cs in self.sets]
