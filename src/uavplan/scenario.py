"""Scenario file models (SPEC §8): validation happens here, once, at the boundary."""

from __future__ import annotations

import json
import math
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_serializer,
    model_validator,
)

__all__ = [
    "ScenarioError",
    "InputModel",
    "Region",
    "Cost",
    "Threat",
    "PopupThreat",
    "ThreatUpdate",
    "Uav",
    "Planner",
    "Simulation",
    "Origin",
    "Scenario",
    "load_scenario",
    "builtin_scenario",
    "BUILTIN_SCENARIOS",
]


#: The largest mesh (a 1414 x 1414 grid) and the most memory the colonies may need.
MAX_NODES = 2_000_000
MAX_PLANNER_GIB = 8.0


class ScenarioError(ValueError):
    """A scenario (or another input file) that cannot be used; the message is one line."""


PositiveFloat = Annotated[float, Field(gt=0)]
Point = tuple[float, float]


class InputModel(BaseModel):
    """The base of every input-file model: unknown keys are errors, numbers are finite, and
    a validated model is frozen."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, frozen=True)


class Region(InputModel):
    """The battlefield rectangle ``[0, width_km] x [0, height_km]`` and its mesh spacing."""

    width_km: PositiveFloat
    height_km: PositiveFloat
    spacing_km: PositiveFloat = 1.0

    @model_validator(mode="after")
    def _mesh_fits(self) -> Region:
        for name in ("width_km", "height_km"):
            cells = getattr(self, name) / self.spacing_km
            if cells < 1:
                raise ValueError(f"{name} must be at least spacing_km ({self.spacing_km})")
        # in floats: a tiny spacing must give a message, not an overflow
        nodes = (self.width_km / self.spacing_km + 1) * (self.height_km / self.spacing_km + 1)
        if not nodes <= 2 * MAX_NODES or self.n_nodes > MAX_NODES:
            count = f"about {nodes:.4g}" if math.isfinite(nodes) else "far too many"
            raise ValueError(
                f"a {self.width_km:g} x {self.height_km:g} km region at spacing_km "
                f"{self.spacing_km:g} has {count} mesh nodes, more than {MAX_NODES:,}"
            )
        return self

    @property
    def n_nodes(self) -> int:
        """Mesh nodes: ``(round(width / h) + 1) * (round(height / h) + 1)``."""
        nx = round(self.width_km / self.spacing_km) + 1
        ny = round(self.height_km / self.spacing_km) + 1
        return int(nx * ny)


class Cost(InputModel):
    """Eq. 3: ``J = f * J_threat + (1 - f) * J_fuel``, plus a keep-out term for planning.

    ``keep_out_per_km`` is added, per km, to every edge that passes inside a threat, so
    that the planners go round a threat whenever any way round exists and cross one only
    when they must (a start, a target or a UAV inside it, or no gap). It steers the search
    only: reported costs are Eq. 3's. ``0`` plans with the paper's soft costs alone.
    """

    threat_weight: float = Field(0.75, ge=0, le=1)
    keep_out_per_km: float = Field(1000.0, ge=0, le=1e9)


class Threat(InputModel):
    """A circular threat: centre, radius and grade (Eq. 2's weight)."""

    center_km: Point
    radius_km: float = Field(gt=0, le=1e5)
    grade: float = Field(1.0, gt=0, le=1e6)


class PopupThreat(Threat):
    """A threat unknown at planning time; it exists from ``appears_at_s`` on."""

    appears_at_s: float = Field(0.0, ge=0)


class ThreatUpdate(InputModel):
    """A known threat whose radius or grade changes at ``at_s`` (the paper's uncertain threats).

    ``threat`` numbers the known threats first (0-based) and then the pop-ups.
    """

    threat: int = Field(ge=0)
    at_s: float = Field(ge=0)
    radius_km: PositiveFloat | None = None
    grade: PositiveFloat | None = None

    @model_validator(mode="after")
    def _changes_something(self) -> ThreatUpdate:
        if self.radius_km is None and self.grade is None:
            raise ValueError("a threat update needs radius_km or grade")
        return self


class Uav(InputModel):
    """One UAV: start, target, speed range and the smallest turn radius it can fly.

    Without ``max_bank_deg`` every turn has radius ``min_turn_radius_km`` whatever the
    speed. With it, the least turn radius at speed ``v`` is ``v^2 / (g tan(max_bank_deg))``
    (a coordinated level turn, ``g = 9.80665 m/s^2``), and ``min_turn_radius_km``, when
    written in the file, is a floor on that radius.
    """

    id: str = Field(min_length=1, max_length=64)
    start_km: Point
    target_km: Point
    speed_mps: tuple[PositiveFloat, PositiveFloat]
    min_turn_radius_km: PositiveFloat = 0.5
    max_bank_deg: float | None = Field(None, gt=0, le=85)

    @field_validator("speed_mps")
    @classmethod
    def _ordered(cls, v: tuple[float, float]) -> tuple[float, float]:
        if v[0] > v[1]:
            raise ValueError(f"min speed {v[0]} is above max speed {v[1]}")
        return v

    @model_validator(mode="after")
    def _distinct(self) -> Uav:
        if self.start_km == self.target_km:
            raise ValueError(f"start_km equals target_km {list(self.start_km)}")
        return self

    @model_serializer(mode="wrap")
    def _as_written(self, handler):
        # with a bank limit, min_turn_radius_km counts only when the file gives it: a dump
        # read back must not turn the default into a floor
        data = handler(self)
        if self.max_bank_deg is not None and "min_turn_radius_km" not in self.model_fields_set:
            data.pop("min_turn_radius_km", None)
        return data


Algorithm = Literal["aco", "exact", "prioritized", "ant-system"]


class Planner(InputModel):
    """Planner settings; defaults are the paper's (§4) with the stronger heuristic.

    ``heuristic: paper`` is Eq. 9 as written; ``heuristic: cost-to-go`` (the default)
    steers each ant by the regret of a move against the exact cost-to-go from one reverse
    Dijkstra per target. ``repair`` (ACO only) reroutes, after the colonies, the
    lower-priority UAV of any pair whose chosen paths still share a node, exactly and
    around the others' nodes, and offers that path to the decider as one more candidate.
    ``hold`` lets UAVs fly holding loops (radius at least their ``min_turn_radius_km``)
    to arrive together when their arrival windows do not meet. ``eta: earliest`` is the
    paper's ETA rule (``T_a = min S``); ``cheapest`` (the default)
    puts the team's total cost first and takes the earliest time that set can make.
    ``conflict_cost`` is what one node shared by two UAVs counts in that total (2000: as
    much as a km inside a threat for each of the two, with the default keep-out term, or
    8000 km of extra path); the ``earliest`` rule avoids shared nodes at any price.
    ``shortcut`` replaces runs of mesh steps in the flown trajectory by straight segments
    wherever that does not raise the path's planning cost (the mesh path itself, its
    waypoints and its cost stay as they are).
    """

    algorithm: Algorithm = "aco"
    heuristic: Literal["cost-to-go", "paper"] = "cost-to-go"
    deposit: Literal["below-mean", "iteration-best", "global-best"] = "below-mean"
    ants: int = Field(20, ge=1, le=20_000)
    iterations: int = Field(20, ge=1, le=100_000)
    alpha: float = Field(3.0, ge=0, le=20)
    beta: float = Field(2.0, ge=0, le=20)
    rho: float = Field(0.7, gt=0, lt=1)
    q: PositiveFloat = 10.0
    tau_min: PositiveFloat = 0.1
    tau_max: PositiveFloat = 10.0
    candidates: int = Field(4, ge=1, le=64)
    max_turn_deg: int = 45
    seed: int = Field(1, ge=0, le=2**63 - 1)
    repair: bool = True
    hold: bool = True
    eta: Literal["cheapest", "earliest"] = "cheapest"
    conflict_cost: float = Field(2000.0, gt=0)
    time_limit_s: PositiveFloat | None = None
    shortcut: bool = True

    @field_validator("max_turn_deg")
    @classmethod
    def _turn(cls, v: int) -> int:
        if v % 45 or not 45 <= v <= 180:
            raise ValueError(f"max_turn_deg must be 45, 90, 135 or 180, got {v}")
        return v

    @model_validator(mode="after")
    def _bounds(self) -> Planner:
        if self.tau_min >= self.tau_max:
            raise ValueError(f"tau_min {self.tau_min} must be below tau_max {self.tau_max}")
        return self


class Simulation(InputModel):
    """Mission clock step and sensor range (SPEC §6).

    ``replan_interval_s`` is the replanning hysteresis: after a replan the team waits at
    least this long before the next one, and news that arrives meanwhile (any number of
    detections and updates) is handled by one replan when the interval is over.
    ``max_time_s`` ends the mission (UAVs still flying are aborted); by default it is three
    times the pre-planned ETA plus ten minutes.
    """

    dt_s: float = Field(1.0, ge=0.01, le=3600)
    sensor_range_km: float = Field(5.0, ge=0, le=1e5)
    replan_interval_s: float = Field(5.0, ge=0)
    max_time_s: PositiveFloat | None = None


class Origin(InputModel):
    """Geodetic position of the region's (0, 0) corner, for exports."""

    lat_deg: float = Field(47.0, ge=-89, le=89)
    lon_deg: float = Field(8.0, ge=-180, le=180)
    alt_m: float = Field(1000.0, ge=-500, le=20_000)


class Scenario(InputModel):
    """A whole scenario file (SPEC §8)."""

    name: str = "scenario"
    description: str = ""
    region: Region
    cost: Cost = Cost()
    threats: list[Threat] = []
    popup_threats: list[PopupThreat] = []
    threat_updates: list[ThreatUpdate] = []
    uavs: list[Uav] = Field(min_length=1, max_length=1000)
    planner: Planner = Planner()
    simulation: Simulation = Simulation()
    origin: Origin = Origin()

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        seen: set[str] = set()
        for k, uav in enumerate(self.uavs):
            if uav.id in seen:
                raise ValueError(f"uavs[{k}].id: duplicate UAV id {uav.id!r}")
            seen.add(uav.id)
            for field in ("start_km", "target_km"):
                x, y = getattr(uav, field)
                if not (0 <= x <= self.region.width_km and 0 <= y <= self.region.height_km):
                    raise ValueError(
                        f"uavs[{k}].{field}: {[x, y]} is outside the region "
                        f"[0, {self.region.width_km}] x [0, {self.region.height_km}]"
                    )
        w, h = self.region.width_km, self.region.height_km
        for name, group in (("threats", self.threats), ("popup_threats", self.popup_threats)):
            for k, t in enumerate(group):
                x, y = t.center_km
                gap = math.hypot(max(0.0, -x, x - w), max(0.0, -y, y - h))
                if gap > t.radius_km:
                    raise ValueError(
                        f"{name}[{k}].center_km: {[x, y]} with radius_km {t.radius_km:g} "
                        f"does not reach the region [0, {w:g}] x [0, {h:g}]"
                    )
        gib = self.planner_memory_gib()
        if gib > MAX_PLANNER_GIB:
            raise ValueError(
                f"uavs: {len(self.uavs)} UAVs x {self.planner.ants} ants on "
                f"{self.region.n_nodes} mesh nodes need about {gib:.1f} GiB, more than "
                f"{MAX_PLANNER_GIB:g}; use fewer UAVs, ants or nodes"
            )
        n_threats = len(self.threats) + len(self.popup_threats)
        for k, upd in enumerate(self.threat_updates):
            if upd.threat >= n_threats:
                raise ValueError(
                    f"threat_updates[{k}].threat: {upd.threat} names no threat "
                    f"(there are {n_threats})"
                )
        return self

    def planner_memory_gib(self) -> float:
        """About how much memory the colonies need: pheromone, cost-to-go, ant paths."""
        r = self.region
        nx = round(r.width_km / r.spacing_km) + 1
        ny = round(r.height_km / r.spacing_km) + 1
        n_uav = len(self.uavs)
        steps = min(nx * ny, 4 * (nx + ny))
        per_colony = r.n_nodes * (8 * 4 + 4 + 4) + self.planner.ants * steps * 8
        return n_uav * per_colony / 2**30

    def all_threats(self) -> list[Threat]:
        """Known threats followed by pop-ups, in the numbering events use."""
        return [*self.threats, *self.popup_threats]

    def warnings(self) -> list[str]:
        """Things that are allowed but worth telling the user."""
        out = []
        for uav in self.uavs:
            for field in ("start_km", "target_km"):
                p = getattr(uav, field)
                for k, t in enumerate(self.threats):
                    if math.dist(p, t.center_km) < t.radius_km:
                        out.append(f"{uav.id} {field} {list(p)} is inside threat {k}")
        return out


def _key(part) -> str:
    """A location part as the user would write it; odd keys quoted, so the line stays one."""
    if isinstance(part, int):
        return f"[{part}]"
    text = str(part)
    return text if text.isprintable() and text.strip() == text and text else json.dumps(text)


def describe_error(err: ValidationError) -> str:
    """One line for the first error: where (as a path of keys), what, and the value."""
    e = err.errors()[0]
    loc = ".".join(_key(p) for p in e["loc"]).replace(".[", "[")
    msg = " ".join(e["msg"].removeprefix("Value error, ").split())
    if e["type"] == "extra_forbidden":
        return f"{loc}: unknown key"
    value = e.get("input")
    if isinstance(value, dict) or not loc:
        return f"{loc}: {msg}" if loc else msg
    text = json.dumps(value, default=str)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{loc}: {msg} (got {text})"


def parse_scenario(data: object, source: str = "scenario") -> Scenario:
    """Validate a parsed YAML/JSON tree; raise :class:`ScenarioError` with one line."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the scenario must be a mapping, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_error(err)}") from None


def read_tree(path: str | Path) -> object:
    """Read a YAML or JSON file into plain Python data, with one-line errors."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ScenarioError(f"{path}: cannot read file: {reason}") from None
    try:
        if path.suffix.lower() == ".json":
            return json.loads(text)
        return yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError, RecursionError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ScenarioError(f"{path}: not valid YAML/JSON: {first}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Load and validate a scenario from a YAML or JSON file.

    A name without a path that matches a built-in scenario (``paper_three_uav``) loads it.
    """
    p = Path(path)
    if not p.exists() and str(path) in BUILTIN_SCENARIOS:
        return builtin_scenario(str(path))
    return parse_scenario(read_tree(p), str(p))


BUILTIN_SCENARIOS = (
    "paper_three_uav",
    "paper_two_uav_one_target",
    "paper_two_uav_common_target",
    "threat_update",
    "small_fixed_wing",
)


def builtin_scenario(name: str = "paper_three_uav") -> Scenario:
    """One of the scenarios shipped with the package."""
    ref = resources.files("uavplan") / "scenarios" / f"{name}.yaml"
    return parse_scenario(yaml.safe_load(ref.read_text(encoding="utf-8")), name)
