"""Reading uavplan's output files: result.json (``uavplan plan``) and mission.json
(``uavplan simulate``).

A file is checked once, at the boundary (:func:`load_output`, :func:`check_output`); the
other functions answer the questions plots, exports and the report ask of a checked file:
the plan each UAV flies last, the threats as the team knew them at a time, per-UAV numbers.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    StrictBool,
    ValidationError,
    model_validator,
)

from .results import MISSION_FORMAT, RESULT_FORMAT
from .scenario import Scenario, ScenarioError, describe_error, parse_scenario, read_tree

__all__ = [
    "RESULT_FORMAT",
    "MISSION_FORMAT",
    "load_output",
    "check_output",
    "is_mission",
    "scenario_of",
    "plans_of",
    "final_plans",
    "threats_at",
    "uav_rows",
    "flown_km",
    "plan_warnings",
    "mission_warnings",
]


# -- reading ---------------------------------------------------------------------------

Finite = Annotated[float, Field(allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
XY = tuple[Finite, Finite]
Window = tuple[Finite, Finite]


class _Read(BaseModel):
    """What the plots, exports and the report read; other keys are allowed and ignored."""

    model_config = ConfigDict(extra="ignore", allow_inf_nan=False)


class _Cost(_Read):
    total: Finite
    threat: NonNeg
    fuel: NonNeg
    inside_threat_km: NonNeg = 0.0


class _Candidate(_Read):
    waypoints_km: list[XY] = Field(min_length=1)
    length_km: NonNeg
    cost: Finite
    flown_length_km: NonNeg | None = None
    window_s: Window | None = None
    chosen: bool = False


class _Hold(_Read):
    loops: int = Field(ge=1, le=10_000)
    radius_km: Positive
    clockwise: StrictBool = False


class _Knot(_Read):
    from_km: NonNeg
    t_s: Finite
    at_km: XY
    speed_mps: Positive


class _PlanUav(_Read):
    id: str
    status: str = "ok"
    waypoints_km: list[XY]
    smoothed_km: list[XY]
    length_km: NonNeg = 0.0
    flown_length_km: NonNeg | None = None
    speed_mps: Positive | None
    departure_s: NonNeg = 0.0
    arrival_s: Finite | None = None
    cost: _Cost | None = None
    candidates: list[_Candidate] = []
    min_turn_radius_km: Positive | None = None
    hold: _Hold | None = None
    inside_threat_km: NonNeg = 0.0
    corners_km: list[XY] = []
    flown_cost: _Cost | None = None
    max_bank_deg_flown: NonNeg | None = None
    max_load_factor: Annotated[float, Field(ge=1, allow_inf_nan=False)] | None = None
    flyable: StrictBool | None = None
    speed_profile: list[_Knot] | None = None
    track: list[tuple[Finite, Finite, Finite]] = []

    @model_validator(mode="after")
    def _flyable(self) -> _PlanUav:
        if self.speed_mps is not None and not (self.waypoints_km and self.smoothed_km):
            raise ValueError("a UAV with a speed needs waypoints_km and smoothed_km")
        knots = self.speed_profile or []
        if any(b.from_km <= a.from_km or b.t_s <= a.t_s for a, b in zip(knots[:-1], knots[1:],
                                                                         strict=True)):
            raise ValueError("speed_profile must go forward in distance and time")
        if knots and (knots[0].from_km != 0.0 or self.flown_length_km is not None
                      and knots[-1].from_km >= self.flown_length_km):
            raise ValueError("speed_profile must start at 0 and end before flown_length_km")
        return self


class _Conflicts(_Read):
    shared_nodes: int = Field(0, ge=0)
    crossings: int = Field(0, ge=0)
    min_separation_km: NonNeg | None = None


class _Plan(_Read):
    scenario: str
    eta_s: Finite | None
    uavs: list[_PlanUav] = Field(min_length=1)
    status: str = "ok"
    planner_status: str | None = None
    notes: list[str] = []
    t_s: NonNeg = 0.0
    common_windows_s: list[Window] = []
    convergence: dict[str, list[Finite | None]] = {}
    conflicts: _Conflicts | None = None

    @model_validator(mode="after")
    def _distinct(self) -> _Plan:
        ids = [u.id for u in self.uavs]
        if len(set(ids)) != len(ids):
            raise ValueError(f"duplicate UAV ids in {ids}")
        return self


class _Result(_Plan):
    format: Literal[RESULT_FORMAT]


class _MissionUav(_Read):
    id: str
    status: str = "arrived"
    track: list[tuple[NonNeg, Finite, Finite, NonNeg]] = Field(min_length=1)
    arrival_s: NonNeg | None = None
    threat_flown: NonNeg = 0.0
    min_turn_radius_km: Positive | None = None
    max_bank_deg_flown: NonNeg | None = None
    flyable: StrictBool | None = None

    @model_validator(mode="after")
    def _in_time(self) -> _MissionUav:
        times = [p[0] for p in self.track]
        if any(b < a for a, b in zip(times[:-1], times[1:], strict=True)):
            raise ValueError("track times go backwards")
        return self


class _Event(_Read):
    t_s: NonNeg
    kind: Literal["detect", "update", "replan", "arrive", "abort"]
    uav: str | None = None
    threat: int | None = Field(None, ge=0)
    eta_s: Finite | None = None
    compute_s: NonNeg | None = None
    detail: str = ""


class _Change(_Read):
    t_s: NonNeg
    radius_km: Positive
    grade: Positive


class _ThreatState(_Read):
    index: int = Field(ge=0)
    center_km: XY
    radius_km: Positive
    grade: Positive = 1.0
    popup: bool
    appears_at_s: NonNeg | None = None
    detected_s: NonNeg | None = None
    history: list[_Change] = []


class _Mission(_Read):
    format: Literal[MISSION_FORMAT]
    scenario: str
    plans: list[_Plan] = Field(min_length=1)
    events: list[_Event]
    uavs: list[_MissionUav] = Field(min_length=1)
    threats: list[_ThreatState]
    arrival_spread_s: NonNeg | None = None
    min_separation_km: NonNeg | None = None


def _within_region(checked, plans, sc: Scenario, source: str) -> None:
    """Every point of the file lies on the battlefield (holding loops may overhang it)."""
    w, h = sc.region.width_km, sc.region.height_km
    pad = max(1.0, 0.1 * max(w, h), 4.0 * max(u.min_turn_radius_km for u in sc.uavs))
    groups = []
    for k, plan in enumerate(plans):
        for j, u in enumerate(plan.uavs):
            where = f"plans[{k}].uavs[{j}]" if len(plans) > 1 or k else f"uavs[{j}]"
            groups.append((f"{where}.waypoints_km", u.waypoints_km))
            groups.append((f"{where}.smoothed_km", u.smoothed_km))
            groups.append((f"{where}.corners_km", u.corners_km))
            groups += [(f"{where}.candidates[{c}]", x.waypoints_km)
                       for c, x in enumerate(u.candidates)]
    if isinstance(checked, _Mission):
        groups += [(f"uavs[{j}].track", [p[1:3] for p in u.track])
                   for j, u in enumerate(checked.uavs)]
    for where, points in groups:
        for x, y in points:
            if not (-pad <= x <= w + pad and -pad <= y <= h + pad):
                raise ScenarioError(f"{source}: {where}: point {[x, y]} is off the region "
                                    f"[0, {w:g}] x [0, {h:g}]")


def _drawn_km(u: _PlanUav) -> float:
    """How long a UAV's file says it flies: its smoothed path plus any holding loops."""
    pts = np.asarray(u.smoothed_km or u.waypoints_km or [(0.0, 0.0)], dtype=float)
    loops = 2 * math.pi * u.hold.radius_km * u.hold.loops if u.hold else 0.0
    return float(np.hypot(*np.diff(pts, axis=0).T).sum()) + loops


def load_output(path: str | Path) -> dict:
    """Read and check a result or mission file; :class:`ScenarioError` if it is neither."""
    return check_output(read_tree(path), str(path))


def check_output(data: object, source: str = "input") -> dict:
    """Check, once, that ``data`` is a uavplan result or mission; return it unchanged.

    The file's fields are validated with the types and ranges the readers rely on, its
    ``scenario_data`` like a scenario file, and the UAVs and threats it names against that
    scenario.

    Raises
    ------
    ScenarioError
        With one line naming the file and the first missing or malformed field.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: not a uavplan result or mission (not a JSON object)")
    fmt = data.get("format")
    if fmt not in (RESULT_FORMAT, MISSION_FORMAT):
        got = "missing" if fmt is None else repr(fmt)[:40]
        raise ScenarioError(
            f"{source}: not a uavplan result or mission (format is {got}; expected "
            f"{RESULT_FORMAT!r} or {MISSION_FORMAT!r})"
        )
    if "scenario_data" not in data:
        raise ScenarioError(f"{source}: missing key 'scenario_data'")
    sc = parse_scenario(data["scenario_data"], f"{source}: scenario_data", max_errors=1)
    model = _Result if fmt == RESULT_FORMAT else _Mission
    try:
        checked = model.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_error(err)}") from None
    speeds = {u.id: u.speed_mps for u in sc.uavs}
    plans = [checked] if fmt == RESULT_FORMAT else checked.plans
    for k, plan in enumerate(plans):
        where = "uavs" if fmt == RESULT_FORMAT else f"plans[{k}].uavs"
        stray = [u.id for u in plan.uavs if u.id not in speeds]
        if stray:
            raise ScenarioError(f"{source}: {where}: UAV {stray[0]!r} is not in scenario_data")
        for j, u in enumerate(plan.uavs):
            lo, hi = speeds[u.id]
            if u.speed_mps is not None and not lo * (1 - 1e-9) <= u.speed_mps <= hi * (1 + 1e-9):
                raise ScenarioError(
                    f"{source}: {where}[{j}].speed_mps: {u.speed_mps:g} is outside the "
                    f"speed range [{lo:g}, {hi:g}] m/s of UAV {u.id!r}")
            if u.flown_length_km is not None and u.flown_length_km > _drawn_km(u) * 1.01 + 0.1:
                raise ScenarioError(
                    f"{source}: {where}[{j}].flown_length_km: {u.flown_length_km:g} is longer "
                    f"than its smoothed_km and holding loops ({_drawn_km(u):.3f} km)")
    _within_region(checked, plans, sc, source)
    if fmt == MISSION_FORMAT:
        if sorted(u.id for u in checked.uavs) != sorted(speeds):
            raise ScenarioError(f"{source}: uavs: the UAVs differ from scenario_data's")
        n = len(sc.all_threats())
        if any(t.index >= n for t in checked.threats) or any(
                e.threat is not None and e.threat >= n for e in checked.events):
            raise ScenarioError(f"{source}: a threat number is beyond the scenario's {n}")
    return data


def is_mission(data: dict) -> bool:
    """Whether ``data`` is a mission (else a single result)."""
    return data.get("format") == MISSION_FORMAT


def scenario_of(data: dict) -> Scenario:
    """The validated scenario the file was made from."""
    return parse_scenario(data["scenario_data"], "scenario_data")


def flown_km(d: dict) -> float:
    """The flown length of a UAV plan or candidate (``flown_length_km``, which counts
    holding loops and may be ``null``), else its path length, else 0."""
    x = d.get("flown_length_km")
    return x if x is not None else d.get("length_km") or 0.0


def plans_of(data: dict) -> list[dict]:
    """Every team plan: the pre-plan first, then one per replanning."""
    return list(data["plans"]) if is_mission(data) else [data]


def final_plans(data: dict) -> dict[str, tuple[dict, dict]]:
    """For each UAV, ``(plan, uav entry)`` of the last plan it is part of, in team order."""
    out: dict[str, tuple[dict, dict]] = {}
    for plan in plans_of(data):
        for u in plan["uavs"]:
            out[u["id"]] = (plan, u)
    order = [u.id for u in scenario_of(data).uavs]
    return dict(sorted(out.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order
                       else len(order)))


def threats_at(data: dict, t_s: float | None = None) -> list[dict]:
    """Every threat of the scenario (known ones first, then pop-ups) as it is at ``t_s``.

    Each item has ``index``, ``center_km``, ``radius_km``, ``grade``, ``popup``,
    ``appears_at_s`` and ``detected_s`` (``None`` for a pop-up the team never saw, and for
    every pop-up of a result). ``t_s=None`` means the end of the mission: every recorded
    radius or grade change applied.
    """
    sc = scenario_of(data)
    base = sc.all_threats()
    n_known = len(sc.threats)
    recorded = {t["index"]: t for t in data["threats"]} if is_mission(data) else {}
    out = []
    for k, t in enumerate(base):
        rec = recorded.get(k, {})
        item = {
            "index": k,
            "center_km": list(t.center_km),
            "radius_km": float(t.radius_km),
            "grade": float(t.grade),
            "popup": k >= n_known,
            "appears_at_s": getattr(t, "appears_at_s", None),
            "detected_s": rec.get("detected_s"),
        }
        for change in rec.get("history") or []:
            if t_s is None or change["t_s"] <= t_s:
                item["radius_km"] = float(change.get("radius_km", item["radius_km"]))
                item["grade"] = float(change.get("grade", item["grade"]))
        out.append(item)
    return out


def _track_length_km(track: list) -> float:
    xy = np.asarray(track, dtype=float).reshape(-1, 4)[:, 1:3]
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0


def uav_rows(data: dict) -> list[dict]:
    """Per-UAV numbers: length, speed, ETA, arrival, threat flown, smallest turn radius, the
    largest bank it needs and whether it is flyable.

    For a result these are the plan's (``threat`` is the planned path's threat cost); for a
    mission, the flown track's, with the speed and ETA of the UAV's last plan.
    ``hold_loops`` and ``inside_threat_km`` (the length of planned path inside threats) are
    added up over the UAV's plans: for a mission, the pre-plan and each replan it is part
    of, as planned (a replan cuts short what the previous plan had left to fly).
    """
    finals = final_plans(data)
    flown = {u["id"]: u for u in data["uavs"]} if is_mission(data) else {}
    rows = []
    for uid, (plan, u) in finals.items():
        mine = [v for p in plans_of(data) for v in p["uavs"] if v["id"] == uid]
        row = {
            "id": uid,
            "status": u.get("status", ""),
            "length_km": flown_km(u),
            "speed_mps": u["speed_mps"],
            "eta_s": plan["eta_s"],
            "arrival_s": u.get("arrival_s"),
            "threat": (u.get("cost") or {}).get("threat"),
            "min_turn_radius_km": u.get("min_turn_radius_km"),
            "max_bank_deg_flown": u.get("max_bank_deg_flown"),
            "flyable": u.get("flyable"),
            "replans": sum(1 for p in plans_of(data)[1:] if any(v["id"] == uid
                                                                   for v in p["uavs"])),
            "hold_loops": sum((v.get("hold") or {}).get("loops", 0) for v in mine),
            "inside_threat_km": sum(v.get("inside_threat_km") or 0.0 for v in mine),
        }
        if uid in flown:
            f = flown[uid]
            speeds = [r[3] for r in f["track"]]
            row.update({
                "status": f.get("status", row["status"]),
                "length_km": _track_length_km(f["track"]),
                "speed_range_mps": [min(speeds), max(speeds)] if speeds else None,
                "arrival_s": f.get("arrival_s"),
                "threat": f.get("threat_flown"),
                "min_turn_radius_km": f.get("min_turn_radius_km"),
                "max_bank_deg_flown": f.get("max_bank_deg_flown"),
                "flyable": f.get("flyable"),
            })
        rows.append(row)
    return rows


# -- warnings ----------------------------------------------------------------------------

#: What a team status other than ``ok`` means for the user.
_STATUS_WARNINGS = {
    "timeout": "planning hit its deadline (status timeout): the UAVs fly the best paths "
               "found by then",
    "infeasible": "status infeasible: a UAV has no path to its target",
    "no_simultaneous_arrival": "status no_simultaneous_arrival: the UAVs cannot arrive "
                               "together; each arrives as close to the others as it can",
    "unflyable": "status unflyable: no set of paths lets every UAV fly its turns within its "
                 "bank limit; the plan's notes say where and what bank they need",
}


def plan_warnings(plan: dict) -> list[str]:
    """What the user must be told about one team plan (a result, or one of a mission's
    ``plans``): its notes (holding loops, km inside threats, no path, ...), then its team
    status when it is not ``ok`` and a planner that hit its deadline."""
    out = list(plan.get("notes") or [])
    status = plan.get("status", "ok")
    if status != "ok":
        out.append(_STATUS_WARNINGS.get(status, f"status {status}"))
    if plan.get("planner_status") == "timeout" and status != "timeout":
        out.append("the planner hit its deadline (planner_status timeout): the paths are the "
                   "best found by then")
    return out


def mission_warnings(data: dict) -> list[tuple[int | None, str]]:
    """Every plan's warnings (:func:`plan_warnings`) with the event each belongs to.

    ``(event index, "pre-plan: ..." or "replan k: ...")``: the index in ``data["events"]``
    of the ``k``-th team replan event (kind ``replan`` with no UAV; plan ``k`` is the one
    it made), ``None`` for the pre-plan.
    """
    replans = [k for k, e in enumerate(data["events"])
               if e["kind"] == "replan" and e.get("uav") is None]
    out = []
    for k, plan in enumerate(plans_of(data)):
        event = replans[min(k, len(replans)) - 1] if k and replans else None
        label = "pre-plan" if k == 0 else f"replan {k}"
        out += [(event, f"{label}: {text}") for text in plan_warnings(plan)]
    return out
