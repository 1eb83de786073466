"""The 2-D mesh (model §1): nodes, the 8-connected move table, the turning rule and edge costs."""

from __future__ import annotations

import copy
from collections.abc import Sequence

import numpy as np
from numba import njit

from .costing import eq3, keep_out_share
from .flight import TurnLimit
from .threats import SAMPLE_T, ThreatDisc, density_at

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


class Mesh:
    """Nodes at ``(i*h, j*h)``, node index ``j * nx + i``, with edge-cost arrays.

    ``neighbor[n, d]`` is the node one step in direction ``d`` from ``n`` (-1 outside the
    region); ``cost[n, d]`` is the planning cost of that edge (``inf`` where there is
    none): Eq. 3's ``J`` from its parts ``threat_cost`` and ``step_km``, plus ``penalty``,
    the keep-out term: ``keep_out_per_km * step_km`` on an edge that samples a point
    inside a threat, a hundredth of that on one that only comes within
    ``keep_out_margin_km`` of one. The arrays are updated in place when a threat is added
    or changed, so planners holding them see the change.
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

        n = np.arange(self.n_nodes)
        self.ix, self.iy = n % self.nx, n // self.nx
        ti = self.ix[:, None] + DIRS[:, 0]
        tj = self.iy[:, None] + DIRS[:, 1]
        inside = (ti >= 0) & (ti < self.nx) & (tj >= 0) & (tj < self.ny)
        self.neighbor = np.where(inside, tj * self.nx + ti, -1).astype(np.int32)
        self.step_km = h * np.hypot(DIRS[:, 0], DIRS[:, 1])
        self._valid = inside

        self._threat_sum = np.zeros((self.n_nodes, 8))
        self._near = np.zeros((self.n_nodes, 8), dtype=np.int32)
        self.threat_cost = np.empty((self.n_nodes, 8))
        self.cost = np.empty((self.n_nodes, 8))
        self.penalty = np.zeros((self.n_nodes, 8))
        for t in self.threats:
            self._accumulate(t, self._reach(t))
        self._refresh(slice(None))  # every node (a slice: no copies)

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
    def _reach(self, t: ThreatDisc) -> np.ndarray:
        """Nodes with an outgoing edge that can sample inside threat ``t``."""
        h = self.spacing_km
        pad = t.radius_km + self.keep_out_margin_km + h * np.sqrt(2.0)
        i0 = max(int(np.floor((t.x_km - pad) / h)), 0)
        i1 = min(int(np.ceil((t.x_km + pad) / h)), self.nx - 1)
        j0 = max(int(np.floor((t.y_km - pad) / h)), 0)
        j1 = min(int(np.ceil((t.y_km + pad) / h)), self.ny - 1)
        if i0 > i1 or j0 > j1:
            return np.empty(0, dtype=np.int64)
        ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
        return (jj * self.nx + ii).ravel()

    def _accumulate(self, t: ThreatDisc, nodes: np.ndarray) -> None:
        """Add threat ``t``'s Eq. 2 sum (before the length factor) to the edges of ``nodes``."""
        if nodes.size == 0:
            return
        h = self.spacing_km
        px = (self.ix[nodes] * h)[:, None, None]
        py = (self.iy[nodes] * h)[:, None, None]
        xs = px + SAMPLE_T * (DIRS[:, 0] * h)[:, None]
        ys = py + SAMPLE_T * (DIRS[:, 1] * h)[:, None]
        dist = np.hypot(xs - t.x_km, ys - t.y_km)
        self._threat_sum[nodes] += t.grade * density_at(dist, t.radius_km).sum(axis=2)
        self._near[nodes] += (dist < t.radius_km + self.keep_out_margin_km).any(axis=2)

    def _refresh(self, nodes: np.ndarray | slice) -> None:
        f = self.threat_weight
        tc = self.step_km * self._threat_sum[nodes]
        self.threat_cost[nodes] = np.where(self._valid[nodes], tc, np.inf)
        share = keep_out_share(self._threat_sum[nodes] > 0.0, self._near[nodes] > 0)
        self.penalty[nodes] = share * self.keep_out_per_km * self.step_km
        total = eq3(tc, self.step_km, f) + self.penalty[nodes]
        self.cost[nodes] = np.where(self._valid[nodes], total, np.inf)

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
        self._threat_sum[nodes] = 0.0
        self._near[nodes] = 0
        mask = np.zeros(self.n_nodes, dtype=bool)
        mask[nodes] = True
        for t in self.threats:
            reach = self._reach(t)
            self._accumulate(t, reach[mask[reach]])
        self._refresh(nodes)
        return nodes

    def in_threat(self, x_km, y_km) -> np.ndarray:
        """Whether points lie strictly inside any threat of the mesh."""
        x = np.asarray(x_km, dtype=float)
        y = np.asarray(y_km, dtype=float)
        out = np.zeros(np.broadcast(x, y).shape, dtype=bool)
        for t in self.threats:
            out |= np.hypot(x - t.x_km, y - t.y_km) < t.radius_km
        return out
