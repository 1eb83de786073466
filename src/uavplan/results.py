"""Result objects (SPEC §9) with a status, and their JSON form."""

from __future__ import annotations

import json
import os
import re
import secrets
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .smoothing import Trajectory

__all__ = ["Candidate", "UavPlan", "TeamPlan", "write_json", "json_ready", "SAMPLE_KM",
           "RESULT_FORMAT", "MISSION_FORMAT"]

#: The ``format`` field of result.json and mission.json.
RESULT_FORMAT = "uavplan-result/1"
MISSION_FORMAT = "uavplan-mission/1"

#: Spacing of the densely sampled smoothed path in result files.
SAMPLE_KM = 0.1


@dataclass(frozen=True, eq=False)
class Candidate:
    """One candidate path: mesh nodes, waypoints (exact ends kept), length and cost."""

    nodes: np.ndarray
    waypoints_km: np.ndarray
    length_km: float
    cost: float
    threat: float
    trajectory: Trajectory
    inside_km: float = 0.0  # length of edges that pass inside a threat
    penalty: float = 0.0  # the keep-out term of the path (see Mesh)

    @property
    def planning_cost(self) -> float:
        """The cost the planners and the decider rank by: Eq. 3 plus the keep-out term."""
        return self.cost + self.penalty

    @property
    def fuel(self) -> float:
        return self.length_km


@dataclass(frozen=True, eq=False)
class UavPlan:
    """The plan of one UAV.

    ``status`` is ``"ok"``, ``"hold"`` (flies holding loops first), ``"timeout"``
    (planning hit its deadline; best path so far), ``"no_simultaneous_arrival"`` or
    ``"infeasible"`` (no path to the target). ``departure_s`` is the mission time at which
    the UAV starts this plan; ``speed_mps * (arrival_s - departure_s)`` is the flown
    (smoothed, holding loops included) length.
    """

    id: str
    status: str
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

    def window_s(self, c: Candidate) -> tuple[float, float]:
        """When candidate ``c`` can arrive flown without holding loops (Eq. 4)."""
        m = c.trajectory.length_km * 1000.0
        vmin, vmax = self.speed_range_mps
        return self.departure_s + m / vmax, self.departure_s + m / vmin

    def to_dict(self, threat_weight: float) -> dict:
        c = self.chosen
        traj = self.trajectory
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
                "total": threat_weight * c.threat + (1 - threat_weight) * c.fuel,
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
            "smoothed_km": traj.sample(SAMPLE_KM).tolist() if traj else [],
            "min_turn_radius_km": traj.min_radius_km if traj else None,
            "hold": {"loops": self.hold[0], "radius_km": self.hold[1],
                     "clockwise": self.hold[2]} if self.hold else None,
            "arrival_windows_s": [list(w) for w in self.windows_s],
            "dead_ants": self.dead_ants,
        }


@dataclass(frozen=True, eq=False)
class TeamPlan:
    """A coordinated team plan: one ETA, a path, a speed and a trajectory per UAV."""

    scenario: str
    planner: str
    seed: int
    status: str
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
    planner_status: str = "approximate"  # OMPL-like: exact | approximate | timeout

    def uav(self, uav_id: str) -> UavPlan:
        return next(u for u in self.uavs if u.id == uav_id)

    def to_dict(self, include_scenario: bool = True) -> dict:
        """SPEC §9's JSON form (``scenario_data`` holds the whole scenario if asked)."""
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
                "pairs": [{"uavs": [a, b], "shared_nodes": k} for a, b, k in self.conflict_pairs],
            },
            "common_windows_s": [list(w) for w in self.common_windows_s],
            "convergence": self.convergence,
            "notes": self.notes,
            "timing": {"plan_s": self.plan_s},
            **extra,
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


def _create_beside(path: Path) -> tuple[int, Path]:
    """A new, empty temporary file in ``path``'s folder, opened for writing.

    It is created with mode 0o666, which the process's umask reduces as for any new file
    (``tempfile.mkstemp`` would make it owner-only, and reading the umask means setting
    it, which other threads would see).
    """
    folder = path.parent
    for _ in range(100):
        tmp = folder / f".{path.name}.{secrets.token_hex(6)}.tmp"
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
    fd, tmp = _create_beside(path)
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(content)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
