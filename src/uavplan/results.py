"""Result objects (model §9) with a status, and their JSON form."""

from __future__ import annotations

import json
import math
import os
import re
import secrets
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from . import separation
from .costing import eq3
from .retiming import Timetable
from .smoothing import FlownCost, Trajectory
from .statuses import EventKind, FlightStatus, MissionStatus, PlannerStatus, PlanStatus

if TYPE_CHECKING:
    from .flight import Envelope, FlownPath, Verdict
    from .scenario import Scenario

__all__ = ["Candidate", "UavPlan", "TeamPlan", "Event", "Leg", "Flight", "ThreatRecord",
           "Replan", "Mission", "write_json", "json_ready", "SAMPLE_KM", "RESULT_FORMAT",
           "MISSION_FORMAT"]

#: The ``format`` field of result.json and mission.json.
RESULT_FORMAT = "uavplan-result/1"
MISSION_FORMAT = "uavplan-mission/1"

#: Spacing of the densely sampled smoothed path in result files.
SAMPLE_KM = 0.1
#: Longest step (s) between two points of a UAV's 4-D ``track`` in result files.
TRACK_S = 1.0


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate path: mesh nodes, waypoints (exact ends kept), length and cost, and
    how it is flown.

    ``length_km``, ``cost``, ``threat``, ``inside_km`` and ``penalty`` are the mesh path's.
    ``flight`` is the polyline flown (shortcut or not) and its timing; ``trajectory`` is
    that flight at the UAV's top speed; ``fastest_flyable_mps`` the top speed at which its
    turns can be flown with a bank limit (0: at none; ``inf`` without a bank limit); and
    ``flown_planning_cost`` its planning cost on the flown geometry when the flight is
    shortcut (``None`` otherwise).
    """

    nodes: np.ndarray
    waypoints_km: np.ndarray
    length_km: float
    cost: float
    threat: float
    trajectory: Trajectory
    inside_km: float = 0.0  # length of edges that pass inside a threat
    penalty: float = 0.0  # the keep-out term of the path (see Mesh)
    flight: FlownPath | None = None
    fastest_flyable_mps: float = math.inf
    flown_planning_cost: float | None = None

    @property
    def planning_cost(self) -> float:
        """The cost the planners rank by: Eq. 3 plus the keep-out term, of the mesh path."""
        return self.cost + self.penalty

    @property
    def flyable(self) -> bool:
        """Whether its turns can be flown at every speed of the UAV's range."""
        return self.flight is None or self.fastest_flyable_mps >= self.flight.limit.speed_mps[1]

    @property
    def ranking_cost(self) -> float:
        """The cost the decider ranks by: the planning cost of what is flown, that is of the
        shortcut trajectory when there is one, else of the mesh path (which is then the
        polyline flown)."""
        return self.planning_cost if self.flown_planning_cost is None \
            else self.flown_planning_cost

    @property
    def fuel(self) -> float:
        return self.length_km


@dataclass(frozen=True, eq=False)
class UavPlan:
    """The plan of one UAV.

    ``status`` is ``OK``, ``HOLD`` (flies holding loops first), ``TIMEOUT`` (planning hit
    its deadline; best path so far), ``NO_SIMULTANEOUS_ARRIVAL``, ``INFEASIBLE`` (no path
    to the target) or ``UNFLYABLE`` (its trajectory needs tighter turns than it can fly:
    ``verdict`` says where). ``departure_s`` is the mission time at which
    the UAV starts this plan; ``speed_mps * (arrival_s - departure_s)`` is the flown
    (smoothed, holding loops included) length. ``flown_cost`` is Eq. 3 on the flown
    trajectory (holding loops included), ``envelope`` the bank, load factor and radius it
    needs at ``speed_mps`` and ``verdict`` whether the UAV can fly it.
    """

    id: str
    status: PlanStatus
    chosen: Candidate | None
    candidates: tuple[Candidate, ...]
    speed_mps: float | None
    arrival_s: float | None
    departure_s: float
    trajectory: Trajectory | None  # flown: holding loops then the smoothed chosen path
    hold: tuple[int, float, bool] | None  # loops, radius (km), clockwise
    windows_s: list[tuple[float, float]]
    start_heading: int
    speed_range_mps: tuple[float, float] = (0.0, 0.0)
    dead_ants: int = 0
    flown_cost: FlownCost | None = None
    envelope: Envelope | None = None
    verdict: Verdict | None = None
    timetable: Timetable | None = None  # a speed profile; None: constant speed_mps

    @property
    def motion(self) -> np.ndarray | None:
        """Where the UAV is when (:mod:`uavplan.separation`); ``None`` if it does not fly."""
        if self.trajectory is None or not self.speed_mps:
            return None
        if self.timetable is not None:
            return self.timetable.motion(self.trajectory)
        return separation.motion(self.trajectory, self.departure_s, self.speed_mps)

    def window_s(self, c: Candidate) -> tuple[float, float]:
        """When candidate ``c`` can arrive flown without holding loops (Eq. 4 on its flight)."""
        lo, hi = c.flight.window_s()
        return self.departure_s + lo, self.departure_s + hi

    def to_dict(self, threat_weight: float) -> dict:
        c = self.chosen
        traj = self.trajectory
        flown = self.flown_cost
        return {
            "id": self.id,
            "status": self.status,
            "waypoints_km": c.waypoints_km.tolist() if c else [],
            "length_km": c.length_km if c else 0.0,
            "flown_length_km": traj.length_km if traj else 0.0,
            "speed_mps": self.speed_mps,
            "departure_s": self.departure_s,
            "speed_range_mps": list(self.speed_range_mps),
            "arrival_s": self.arrival_s,
            "cost": {
                "total": eq3(c.threat, c.fuel, threat_weight),
                "threat": c.threat,
                "fuel": c.fuel,
            } if c else None,
            "inside_threat_km": c.inside_km if c else 0.0,
            "candidates": [
                {"waypoints_km": k.waypoints_km.tolist(), "length_km": k.length_km,
                 "cost": k.cost, "flown_length_km": k.trajectory.length_km,
                 "window_s": list(self.window_s(k)), "chosen": k is c}
                for k in self.candidates
            ],
            "corners_km": c.flight.corners_km.tolist() if c and c.flight else [],
            "flown_cost": {"total": flown.total, "threat": flown.threat, "fuel": flown.fuel,
                           "inside_threat_km": flown.inside_km} if flown else None,
            "smoothed_km": traj.sample(SAMPLE_KM).tolist() if traj else [],
            "min_turn_radius_km": traj.min_radius_km if traj else None,
            **_flyability(self.envelope, self.verdict),
            "hold": {"loops": self.hold[0], "radius_km": self.hold[1],
                     "clockwise": self.hold[2]} if self.hold else None,
            "speed_profile": _profile(self.timetable, traj),
            "track": separation.track(self.motion, TRACK_S).tolist() if traj else [],
            "arrival_windows_s": [list(w) for w in self.windows_s],
            "dead_ants": self.dead_ants,
        }


def _profile(table: Timetable | None, traj: Trajectory | None) -> list[dict] | None:
    """A speed profile as its speed changes: from arc length ``from_km`` (at ``at_km``,
    passed at ``t_s``) on, ``speed_mps``; ``None`` for a constant speed."""
    if table is None or table.changes == 0:
        return None
    at = traj.at(table.s_km[:-1])
    return [{"from_km": float(s), "t_s": float(t), "at_km": [float(x), float(y)],
             "speed_mps": float(v)}
            for s, t, (x, y), v in zip(table.s_km[:-1], table.t_s[:-1], at, table.speeds_mps,
                                       strict=True)]


def _flyability(envelope: Envelope | None, verdict: Verdict | None) -> dict:
    """The bank and load factor a trajectory needs, whether it is flyable and, where it is
    not, what it would need (``unflyable``: one item per turn)."""
    return {
        "max_bank_deg_flown": envelope.max_bank_deg_flown if envelope else None,
        "max_load_factor": envelope.max_load_factor if envelope else None,
        "flyable": verdict.flyable if verdict else None,
        "unflyable": [{"corner_km": list(p.corner_km), "reason": p.reason,
                       "radius_km": p.radius_km, "speed_mps": p.speed_mps,
                       "needed_bank_deg": p.needed_bank_deg, "threat": p.threat}
                      for p in verdict.problems] if verdict else [],
    }


@dataclass(frozen=True, eq=False)
class TeamPlan:
    """A coordinated team plan: one ETA, a path, a speed and a trajectory per UAV."""

    scenario: str
    planner: str
    seed: int
    status: PlanStatus
    eta_s: float | None
    uavs: tuple[UavPlan, ...]
    shared_nodes: int
    crossings: int
    min_separation_km: float | None
    conflict_pairs: list[tuple[str, str, int]]
    common_windows_s: list[tuple[float, float]]
    convergence: dict[str, list[float]]
    plan_s: float
    threat_weight: float
    notes: list[str] = field(default_factory=list)
    scenario_data: dict | None = None  # the validated scenario, for plots and exports
    planner_status: PlannerStatus = PlannerStatus.APPROXIMATE
    separation_km: float | None = None
    violations: tuple[separation.Violation, ...] = ()

    def uav(self, uav_id: str) -> UavPlan:
        return next(u for u in self.uavs if u.id == uav_id)

    def to_dict(self, include_scenario: bool = True) -> dict:
        """model §9's JSON form (``scenario_data`` holds the whole scenario if asked)."""
        extra = {"scenario_data": self.scenario_data} if include_scenario else {}
        return json_ready({
            "format": RESULT_FORMAT,
            "scenario": self.scenario,
            "planner": self.planner,
            "seed": self.seed,
            "status": self.status,
            "planner_status": self.planner_status,
            "eta_s": self.eta_s,
            "uavs": [u.to_dict(self.threat_weight) for u in self.uavs],
            "conflicts": {
                "shared_nodes": self.shared_nodes,
                "crossings": self.crossings,
                "min_separation_km": self.min_separation_km,
                "separation_km": self.separation_km,
                "violations": [v.to_dict() for v in self.violations],
                "pairs": [{"uavs": [a, b], "shared_nodes": k} for a, b, k in self.conflict_pairs],
            },
            "common_windows_s": [list(w) for w in self.common_windows_s],
            "convergence": self.convergence,
            "notes": self.notes,
            "timing": {"plan_s": self.plan_s},
            **extra,
        })


@dataclass(frozen=True)
class Event:
    """One line of the mission timeline (model §10)."""

    t_s: float
    kind: EventKind
    uav: str | None = None
    threat: int | None = None
    eta_s: float | None = None
    compute_s: float | None = None
    detail: str = ""


@dataclass(frozen=True, eq=False)
class Leg:
    """A stretch of flight: ``trajectory`` from arc length 0 at ``t0_s``, at ``speed_mps``,
    or, with a ``timetable`` (a speed profile), at the speeds it gives along the way."""

    t0_s: float
    trajectory: Trajectory
    speed_mps: float
    timetable: Timetable | None = None

    def s_at(self, t_s):
        """The arc length (km) flown at mission time ``t_s``."""
        if self.timetable is not None:
            return self.timetable.s_at(t_s)
        return self.speed_mps * (np.asarray(t_s, dtype=float) - self.t0_s) / 1000.0

    def time_at(self, s_km: float) -> float:
        """When arc length ``s_km`` is flown."""
        if self.timetable is not None:
            return float(self.timetable.time_at(s_km))
        return self.t0_s + s_km * 1000.0 / self.speed_mps

    def speed_at(self, t_s: float) -> float:
        """The speed flown at mission time ``t_s``."""
        if self.timetable is None:
            return self.speed_mps
        table = self.timetable
        k = int(np.clip(np.searchsorted(table.t_s, t_s, side="right") - 1, 0,
                        len(table.t_s) - 2))
        return float(table.speeds_mps[k])

    @property
    def motion(self) -> np.ndarray:
        """The leg flown to its end (:mod:`uavplan.separation`)."""
        if self.timetable is not None:
            return self.timetable.motion(self.trajectory)
        return separation.motion(self.trajectory, self.t0_s, self.speed_mps)

    @property
    def end_s(self) -> float:
        """When the leg's trajectory ends."""
        if self.timetable is not None:
            return float(self.timetable.t_s[-1])
        return self.t0_s + self.trajectory.length_km * 1000.0 / self.speed_mps


@dataclass(frozen=True, eq=False)
class Flight:
    """What one UAV flew in a mission: its track every ``dt_s`` (``[t_s, x_km, y_km,
    speed_mps]`` rows), how it ended, the threat cost flown, and the legs it flew (each
    replan starts a new one), from which :meth:`position` is exact. ``envelope`` and
    ``verdict`` are those of the stretches of the legs it flew, each at its speed (the
    turn radius against its speed; the threats are the plans' to judge)."""

    id: str
    status: FlightStatus
    track: np.ndarray
    arrival_s: float | None
    threat_flown: float
    min_turn_radius_km: float | None
    legs: tuple[Leg, ...]
    envelope: Envelope | None = None
    verdict: Verdict | None = None

    def position(self, t_s: float) -> np.ndarray:
        """Where the UAV was at mission time ``t_s`` (km)."""
        leg = next((g for g in reversed(self.legs) if g.t0_s <= t_s + 1e-12), self.legs[0])
        return leg.trajectory.at(leg.s_at(t_s))

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "status": self.status,
            "track": self.track.tolist(),
            "arrival_s": self.arrival_s,
            "threat_flown": self.threat_flown,
            "min_turn_radius_km": self.min_turn_radius_km,
            **_flyability(self.envelope, self.verdict),
        }


@dataclass(frozen=True)
class ThreatRecord:
    """A threat as the mission met it: where it ended up (``center_km``), its radius and
    grade as the scenario gives them, when a pop-up appeared and was detected, and its
    changes (``history``: ``{t_s, radius_km, grade}`` each)."""

    index: int
    center_km: tuple[float, float]
    radius_km: float
    grade: float
    popup: bool
    appears_at_s: float | None
    detected_s: float | None
    history: tuple[dict, ...] = ()


class Replan(NamedTuple):
    """A plan of a mission: when it was made, why (``preplan``, ``popup``, ``update``)."""

    t_s: float
    cause: str
    plan: TeamPlan


@dataclass(frozen=True, eq=False)
class Mission:
    """A simulated mission: the plans, the timeline and what each UAV flew."""

    scenario: Scenario
    seed: int
    plans: tuple[Replan, ...]  # the pre-plan first
    events: tuple[Event, ...]
    uavs: tuple[Flight, ...]
    threats: tuple[ThreatRecord, ...]
    arrival_spread_s: float | None
    min_separation_km: float | None
    simulate_s: float
    status: MissionStatus

    @property
    def replans(self) -> int:
        return len(self.plans) - 1

    def flight(self, uav_id: str) -> Flight:
        return next(u for u in self.uavs if u.id == uav_id)

    def position(self, uav_id: str, t_s: float) -> np.ndarray:
        """Where a UAV was at mission time ``t_s`` (km), from its flown trajectories."""
        return self.flight(uav_id).position(t_s)

    def to_dict(self) -> dict:
        """model §10's JSON form."""
        plans = []
        for k, (t, cause, plan) in enumerate(self.plans):
            d = plan.to_dict(include_scenario=False)
            d.update({"t_s": t, "cause": cause, "replan": k})
            plans.append(d)
        return json_ready({
            "format": MISSION_FORMAT,
            "scenario": self.scenario.name,
            "seed": self.seed,
            "status": self.status,
            "plans": plans,
            "events": [asdict(e) for e in self.events],
            "uavs": [u.to_dict() for u in self.uavs],
            "threats": [{**asdict(t), "center_km": list(t.center_km),
                         "history": list(t.history)} for t in self.threats],
            "arrival_spread_s": self.arrival_spread_s,
            "min_separation_km": self.min_separation_km,
            "timing": {
                "simulate_s": self.simulate_s,
                "replan_s": [e.compute_s for e in self.events if e.kind == EventKind.REPLAN],
            },
            "scenario_data": self.scenario.model_dump(mode="json"),
        })


def json_ready(obj):
    """Plain JSON data: numpy scalars become Python ones, non-finite floats ``None``."""
    if isinstance(obj, dict):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        f = float(obj)
        return f if np.isfinite(f) else None
    if isinstance(obj, str):
        return str(obj)  # a status enum becomes its plain value
    return obj


def write_json(path: str | Path, data: dict) -> None:
    """Write JSON atomically: a temporary file in the same folder, then a rename."""
    write_atomic(path, dumps(data))


_NUMBERS = re.compile(r"\[\s*([-0-9.eE+]+(?:,\s*[-0-9.eE+]+)*)\s*\]")


def dumps(data: dict) -> str:
    """Indented JSON with innermost lists of numbers kept on one line."""
    text = json.dumps(data, indent=1, allow_nan=False)
    return _NUMBERS.sub(lambda m: "[" + re.sub(r"\s+", "", m.group(1)).replace(",", ", ") + "]",
                        text) + "\n"


def create_beside(path: Path, suffix: str = ".tmp") -> tuple[int, Path]:
    """A new, empty temporary file in ``path``'s folder (its name ends in ``suffix``),
    opened for writing: ``(file descriptor, path)``.

    It is created with mode 0o666, which the process's umask reduces as for any new file
    (``tempfile.mkstemp`` would make it owner-only, and reading the umask means setting
    it, which other threads would see).
    """
    folder = path.parent
    for _ in range(100):
        tmp = folder / f".{path.name}.{secrets.token_hex(6)}{suffix}"
        try:
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as e:  # name the file the user asked for, not the temporary one
            raise OSError(e.errno, f"cannot write: {e.strerror}", str(path)) from None
    raise FileExistsError(f"{folder}: no free temporary name for {path.name}")


def write_atomic(path: str | Path, content: str | bytes) -> None:
    """Write a file atomically (temp file, fsync, rename); the old file stays until then."""
    path = Path(path)
    mode = "wb" if isinstance(content, bytes) else "w"
    fd, tmp = create_beside(path)
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(content)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
