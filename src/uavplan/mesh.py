"""The 2-D mesh (model §1): nodes, the 8-connected move table, the turning rule and edge costs."""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
from numba import njit

from .costing import MARGIN_SHARE
from .flight import TurnLimit
from .threats import SAMPLE_T, ThreatDisc

__all__ = ["DIRS", "DIR_OF", "Mesh", "turn_steps", "allowed_turn", "step_dir"]

#: Move directions, counter-clockwise from east in 45-degree steps.
DIRS = np.array([[1, 0], [1, 1], [0, 1], [-1, 1], [-1, 0], [-1, -1], [0, -1], [1, -1]])

#: The direction of a step ``(dx, dy)``, at index ``(dy + 1) * 3 + (dx + 1)``; -1 where
#: there is no step, like a heading of -1 ("no heading yet").
DIR_OF = np.array([5, 6, 7, 4, -1, 0, 3, 2, 1], dtype=np.int64)


def turn_steps(max_turn_deg: int) -> int:
    """The largest heading change allowed, in 45-degree steps (1 to 4)."""
    return int(max_turn_deg) // 45


@njit(cache=True, inline="always")
def allowed_turn(d_from, d_to, max_steps):
    """Whether a move in direction ``d_to`` may follow one in ``d_from`` (-1: no heading
    yet) when headings may change by at most ``max_steps`` 45-degree steps (the planners'
    kernels and Python callers share this one rule)."""
    if d_from < 0:
        return True
    diff = (d_to - d_from) % 8
    return min(diff, 8 - diff) <= max_steps


@njit(cache=True, inline="always")
def step_dir(a, b, nx):
    """The direction of the step from node ``a`` to its neighbour ``b`` (``nx`` nodes a row)."""
    return DIR_OF[(b // nx - a // nx + 1) * 3 + b % nx - a % nx + 1]


def _rows(threats: Sequence[ThreatDisc]) -> np.ndarray:
    """Threat discs as ``(x, y, radius, grade)`` rows, in order (what the kernels take)."""
    rows = [(t.x_km, t.y_km, t.radius_km, t.grade) for t in threats]
    return np.array(rows, dtype=float).reshape(-1, 4)


#: Mesh rows per job of the edge-cost kernel, and the threat reach (nodes summed over the
#: threats) from which the jobs go on uavplan's threads: below, the pool costs more than
#: the edges take (about 0.3 microseconds a node and threat).
EDGE_ROWS = 16
PARALLEL_REACH = 10_000


@njit(cache=True)
def _neighbors(nx, ny):
    """``neighbor[n, d]``: the node one step in direction ``d`` from ``n``, -1 outside."""
    out = np.empty((nx * ny, 8), dtype=np.int32)
    for j in range(ny):
        for i in range(nx):
            for d in range(8):
                ti, tj = i + DIRS[d, 0], j + DIRS[d, 1]
                inside = 0 <= ti < nx and 0 <= tj < ny
                out[j * nx + i, d] = tj * nx + ti if inside else -1
    return out


@njit(cache=True, nogil=True)
def _edge_rows(j0, j1, nx, h, threats, boxes, margin_km, weight, keep_out, step_km, neighbor,
               mask, threat_sum, near, threat_cost, penalty, cost):
    """The edge costs of the nodes ``mask`` marks in rows ``j0..j1 - 1`` (model §2).

    Each threat (rows of ``threats``: x, y, radius, grade), in order, adds to the edges of
    the nodes in its box (``boxes``: i0, i1, j0, j1, :meth:`Mesh._box`) Eq. 2's sum over
    the samples :data:`~uavplan.threats.SAMPLE_T` of the edge (before the length factor),
    ``grade * g`` with ``g`` of :func:`~uavplan.threats.density_at`, into ``threat_sum``,
    and counts in ``near`` the threats a sample comes within ``radius + margin_km`` of.
    Then ``threat_cost`` (Eq. 2), ``penalty`` (the keep-out term of
    :func:`~uavplan.costing.keep_out_share`) and ``cost`` (Eq. 3 plus the penalty) follow,
    ``inf`` where there is no edge. The float operations are numpy's, in numpy's order
    (samples summed one after the other).
    """
    ns = SAMPLE_T.shape[0]
    for j in range(j0, j1):
        py = j * h
        for k in range(threats.shape[0]):
            if j < boxes[k, 2] or j > boxes[k, 3]:
                continue
            cx, cy, radius, grade = threats[k, 0], threats[k, 1], threats[k, 2], threats[k, 3]
            for i in range(boxes[k, 0], boxes[k, 1] + 1):
                n = j * nx + i
                if not mask[n]:
                    continue
                px = i * h
                for d in range(8):
                    sx, sy = DIRS[d, 0] * h, DIRS[d, 1] * h
                    g_sum = 0.0
                    hit = False
                    for s in range(ns):
                        dist = np.hypot(px + SAMPLE_T[s] * sx - cx, py + SAMPLE_T[s] * sy - cy)
                        q = dist / radius
                        g = 0.0
                        if q < 1.0:
                            m = max(q, 1e-3)
                            m *= m
                            g = 1.0 / (m * m)
                        g_sum += g
                        hit |= dist < radius + margin_km
                    threat_sum[n, d] += grade * g_sum
                    near[n, d] += hit
        for n in range(j * nx, (j + 1) * nx):
            if not mask[n]:
                continue
            for d in range(8):
                total = threat_sum[n, d]
                tc = step_km[d] * total
                share = 1.0 if total > 0.0 else (MARGIN_SHARE if near[n, d] > 0 else 0.0)
                pen = share * keep_out * step_km[d]
                penalty[n, d] = pen
                if neighbor[n, d] < 0:
                    threat_cost[n, d] = cost[n, d] = np.inf
                else:
                    threat_cost[n, d] = tc
                    cost[n, d] = weight * tc + (1.0 - weight) * step_km[d] + pen


class Mesh:
    """Nodes at ``(i*h, j*h)``, node index ``j * nx + i``, with edge-cost arrays.

    ``neighbor[n, d]`` is the node one step in direction ``d`` from ``n`` (-1 outside the
    region); ``cost[n, d]`` is the planning cost of that edge (``inf`` where there is
    none): Eq. 3's ``J`` from its parts ``threat_cost`` and ``step_km``, plus ``penalty``,
    the keep-out term: ``keep_out_per_km * step_km`` on an edge that samples a point
    inside a threat, a hundredth of that on one that only comes within
    ``keep_out_margin_km`` of one. The arrays are updated in place when a threat is added
    or changed, so planners holding them see the change. ``threats`` are the threat discs
    and ``threat_rows`` the same as ``(x, y, radius, grade)`` rows, for the kernels.
    """

    def __init__(
        self,
        width_km: float,
        height_km: float,
        spacing_km: float,
        threats: Sequence[ThreatDisc] = (),
        threat_weight: float = 0.75,
        keep_out_per_km: float = 0.0,
        keep_out_margin_km: float = 0.0,
    ) -> None:
        h = float(spacing_km)
        self.spacing_km = h
        self.nx = int(round(width_km / h)) + 1
        self.ny = int(round(height_km / h)) + 1
        self.n_nodes = self.nx * self.ny
        self.threat_weight = float(threat_weight)
        self.keep_out_per_km = float(keep_out_per_km)
        self.keep_out_margin_km = float(keep_out_margin_km)
        self.threats: list[ThreatDisc] = list(threats)
        self.threat_rows = _rows(self.threats)

        self.neighbor = _neighbors(self.nx, self.ny)
        self.step_km = h * np.hypot(DIRS[:, 0], DIRS[:, 1])

        self._threat_sum = np.zeros((self.n_nodes, 8))
        self._near = np.zeros((self.n_nodes, 8), dtype=np.int32)
        self.threat_cost = np.empty((self.n_nodes, 8))
        self.cost = np.empty((self.n_nodes, 8))
        self.penalty = np.empty((self.n_nodes, 8))
        self._edges(np.ones(self.n_nodes, dtype=np.bool_), 0, self.ny)

    @classmethod
    def from_scenario(cls, scenario, include_popups: bool = False) -> Mesh:
        """The mesh of a scenario with its known threats (and, if asked, its pop-ups).

        The keep-out margin is how far the smoother's arcs can cut a corner: a fillet of
        radius ``r`` at a turn of ``max_turn_deg`` comes ``r (1 / cos(turn / 2) - 1)``
        closer to a threat inside the turn than the corner node; ``r`` is the largest turn
        radius a UAV may fly (at its top speed, with a bank limit).
        """
        threats = scenario.all_threats() if include_popups else scenario.threats
        r = max(TurnLimit.of(u).planning_radius_km for u in scenario.uavs)
        half = np.radians(scenario.planner.max_turn_deg) / 2.0
        margin = r * (1.0 / np.cos(min(half, np.radians(80.0))) - 1.0)
        return cls(
            scenario.region.width_km,
            scenario.region.height_km,
            scenario.region.spacing_km,
            [ThreatDisc(*t.center_km, t.radius_km, t.grade) for t in threats],
            scenario.cost.threat_weight,
            scenario.cost.keep_out_per_km,
            margin,
        )

    def copy(self) -> Mesh:
        """A mesh whose threats and edge costs can change (:meth:`set_threat`) without
        changing this one's; the node geometry is shared."""
        out = copy.copy(self)
        out.threats = list(self.threats)
        for name in ("_threat_sum", "_near", "threat_cost", "cost", "penalty"):
            setattr(out, name, getattr(self, name).copy())
        return out

    # -- geometry ---------------------------------------------------------------------------
    def xy(self, nodes) -> np.ndarray:
        """Kilometre coordinates of nodes, shape ``(..., 2)``."""
        nodes = np.asarray(nodes)
        return np.stack([nodes % self.nx, nodes // self.nx], axis=-1) * self.spacing_km

    def node_at(self, x_km: float, y_km: float) -> int:
        """The mesh node nearest to a point (clamped into the mesh)."""
        i = min(max(int(round(x_km / self.spacing_km)), 0), self.nx - 1)
        j = min(max(int(round(y_km / self.spacing_km)), 0), self.ny - 1)
        return j * self.nx + i

    def direction(self, a: int, b: int) -> int:
        """The direction index of the step ``a -> b`` between neighbouring nodes."""
        return int(self.directions(np.array([a, b]))[0])

    def directions(self, nodes) -> np.ndarray:
        """The direction index of every step of a path of neighbouring nodes."""
        nodes = np.asarray(nodes, dtype=np.int64)
        dx = np.diff(nodes % self.nx)
        dy = np.diff(nodes // self.nx)
        return DIR_OF[(dy + 1) * 3 + dx + 1]

    def path_cost(self, nodes) -> float:
        """The planning cost (edge costs summed) of a path of neighbouring nodes."""
        nodes = np.asarray(nodes, dtype=np.int64)
        return float(self.cost[nodes[:-1], self.directions(nodes)].sum())

    # -- threats ----------------------------------------------------------------------------
    def _box(self, t: ThreatDisc) -> tuple[int, int, int, int]:
        """The columns ``i0..i1`` and rows ``j0..j1`` of the nodes with an outgoing edge that
        can sample inside threat ``t`` (empty when ``i0 > i1`` or ``j0 > j1``)."""
        h = self.spacing_km
        pad = t.radius_km + self.keep_out_margin_km + h * np.sqrt(2.0)
        return (max(int(np.floor((t.x_km - pad) / h)), 0),
                min(int(np.ceil((t.x_km + pad) / h)), self.nx - 1),
                max(int(np.floor((t.y_km - pad) / h)), 0),
                min(int(np.ceil((t.y_km + pad) / h)), self.ny - 1))

    def _reach(self, t: ThreatDisc) -> np.ndarray:
        """Nodes with an outgoing edge that can sample inside threat ``t``."""
        i0, i1, j0, j1 = self._box(t)
        if i0 > i1 or j0 > j1:
            return np.empty(0, dtype=np.int64)
        ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
        return (jj * self.nx + ii).ravel()

    def _edges(self, mask: np.ndarray, j0: int, j1: int) -> None:
        """Recompute the edge costs of the nodes ``mask`` marks in rows ``j0..j1 - 1``, from
        all threats in order, on uavplan's threads when there is enough of it
        (:data:`PARALLEL_REACH`); their ``_threat_sum`` and ``_near`` must be zero."""
        from . import _search as S  # it imports this module

        boxes = np.array([self._box(t) for t in self.threats], dtype=np.int64).reshape(-1, 4)
        reach = int(np.sum(np.clip(boxes[:, 1] - boxes[:, 0] + 1, 0, None)
                           * np.clip(boxes[:, 3] - boxes[:, 2] + 1, 0, None)))
        rows = [(a, min(a + EDGE_ROWS, j1)) for a in range(j0, j1, EDGE_ROWS)]
        S.on_threads(lambda r: _edge_rows(
            r[0], r[1], self.nx, self.spacing_km, self.threat_rows, boxes, self.keep_out_margin_km,
            self.threat_weight, self.keep_out_per_km, self.step_km, self.neighbor, mask,
            self._threat_sum, self._near, self.threat_cost, self.penalty, self.cost),
            rows, reach >= PARALLEL_REACH)

    def set_threat(self, index: int | None, threat: ThreatDisc) -> np.ndarray:
        """Add a threat (``index=None``) or replace threat ``index``; return the nodes touched.

        Only the edges the old or the new threat reaches are recomputed, from all threats
        in order, so the result is bit-identical to a mesh built with the new threat list.
        """
        if index is None:
            self.threats.append(threat)
            nodes = self._reach(threat)
        else:
            nodes = np.union1d(self._reach(self.threats[index]), self._reach(threat))
            self.threats[index] = threat
        self.threat_rows = _rows(self.threats)
        if nodes.size:
            self._threat_sum[nodes] = 0.0
            self._near[nodes] = 0
            mask = np.zeros(self.n_nodes, dtype=np.bool_)
            mask[nodes] = True
            self._edges(mask, int(nodes.min()) // self.nx, int(nodes.max()) // self.nx + 1)
        return nodes

    def in_threat(self, x_km, y_km) -> np.ndarray:
        """Whether points lie strictly inside any threat of the mesh."""
        x = np.asarray(x_km, dtype=float)
        y = np.asarray(y_km, dtype=float)
        out = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        for t in self.threats:
            out |= np.hypot(x - t.x_km, y - t.y_km) < t.radius_km
        return out
