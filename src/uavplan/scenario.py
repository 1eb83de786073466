"""Scenario file models: validation happens here, once, at the boundary.

Every point of a scenario (``start_km``, ``target_km``, ``center_km``) may be given in
degrees instead (``start_latlon: [lat_deg, lon_deg]``, ...): it is converted to local km
through the scenario's ``origin`` while the file is validated, so that a validated
:class:`Scenario` holds km only.
"""

from __future__ import annotations

import difflib
import json
import math
import typing
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    TypeAdapter,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_serializer,
    model_validator,
)

from .planners import PLANNER_NAMES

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
    "parse_scenario",
    "read_tree",
    "describe_error",
    "describe_errors",
    "builtin_scenario",
    "BUILTIN_SCENARIOS",
    "LATLON_DECIMALS",
    "MAX_ERRORS",
]


#: The largest mesh (a 1414 x 1414 grid) and the most memory the colonies may need.
MAX_NODES = 2_000_000
MAX_PLANNER_GIB = 8.0


#: Kilometres converted from ``*_latlon`` points are rounded to this many decimals (1e-9 km,
#: a micrometre): the round trip km -> lat/lon -> km is exact for points written in km with
#: at most 9 decimals (its error is below 1e-11 km over regions of 1000 km).
LATLON_DECIMALS = 9

#: At most this many validation errors of one file are reported.
MAX_ERRORS = 10


class ScenarioError(ValueError):
    """A scenario (or another input file) that cannot be used.

    The message is one line per problem, each naming the file and the field.
    """


PositiveFloat = Annotated[float, Field(gt=0)]
Point = tuple[float, float]
LatLon = tuple[Annotated[float, Field(ge=-90, le=90)], Annotated[float, Field(ge=-180, le=180)]]
_LATLON = TypeAdapter(LatLon, config=ConfigDict(allow_inf_nan=False))


def _latlon_field(km: str):
    return Field(None, exclude=True, description=f"[lat_deg, lon_deg] instead of {km}, "
                                                 "converted through the scenario's origin")


def _either_form(*names: str):
    """JSON Schema of a model whose points ``name_km`` may be given as ``name_latlon``."""

    def edit(schema: dict) -> None:
        kms = {f"{n}_km" for n in names}
        schema["required"] = [r for r in schema.get("required", []) if r not in kms]
        schema["allOf"] = [{"oneOf": [{"required": [f"{n}_km"]}, {"required": [f"{n}_latlon"]}]}
                           for n in names]

    return edit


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


class _Points(InputModel):
    """A model with points ``name_km`` that the file may give as ``name_latlon`` instead.

    :class:`Scenario` converts the lat/lon form before the model is validated; a lat/lon
    left over means that both forms were given (or that its value is not valid, which
    the field reports).
    """

    _POINTS: typing.ClassVar[tuple[str, ...]] = ()

    @model_validator(mode="after")
    def _one_form(self):
        both = [n for n in self._POINTS if getattr(self, f"{n}_latlon") is not None]
        if both:
            raise ValueError("\n".join(f"{n}_km and {n}_latlon are both given; give one"
                                       for n in both))
        return self


class Threat(_Points):
    """A circular threat: centre (or ``center_latlon``), radius and grade (Eq. 2's weight)."""

    model_config = ConfigDict(json_schema_extra=_either_form("center"))
    _POINTS = ("center",)

    center_km: Point
    center_latlon: LatLon | None = _latlon_field("center_km")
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


class Uav(_Points):
    """One UAV: start, target (in km or lat/lon), speed range and the smallest turn radius
    it can fly.

    Without ``max_bank_deg`` every turn has radius ``min_turn_radius_km`` whatever the
    speed. With it, the least turn radius at speed ``v`` is ``v^2 / (g tan(max_bank_deg))``
    (a coordinated level turn, ``g = 9.80665 m/s^2``), and ``min_turn_radius_km``, when
    written in the file, is a floor on that radius.
    """

    model_config = ConfigDict(json_schema_extra=_either_form("start", "target"))
    _POINTS = ("start", "target")

    id: str = Field(min_length=1, max_length=64)
    start_km: Point
    start_latlon: LatLon | None = _latlon_field("start_km")
    target_km: Point
    target_latlon: LatLon | None = _latlon_field("target_km")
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


Algorithm = Literal[PLANNER_NAMES]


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

    ``deconfliction`` is what keeps the UAVs apart: ``space-time`` (the default) keeps every
    two UAVs at least ``separation_km`` apart at every instant, flying their trajectories
    at their speeds, with speed changes along the way where ``speed_profiles`` allows them;
    ``nodes`` keeps their mesh paths from sharing nodes (the paper's spatial reading);
    ``none`` does not deconflict.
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
    deconfliction: Literal["space-time", "nodes", "none"] = "space-time"
    separation_km: PositiveFloat = 1.0
    speed_profiles: bool = True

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
    """Mission clock step and sensor range.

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
    """Geodetic position of the region's (0, 0) corner: for points given in lat/lon, and
    for exports."""

    lat_deg: float = Field(47.0, ge=-89, le=89)
    lon_deg: float = Field(8.0, ge=-180, le=180)
    alt_m: float = Field(1000.0, ge=-500, le=20_000)


class Scenario(InputModel):
    """A whole scenario file."""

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

    @model_validator(mode="before")
    @classmethod
    def _latlon_to_km(cls, data: object, info: ValidationInfo) -> object:
        """Points given in lat/lon become km; ``info.context["latlon"]`` records which."""
        if not isinstance(data, dict):
            return data
        data, converted = _points_to_km(data)
        if isinstance(info.context, dict):
            info.context["latlon"] = converted
        return data

    @model_validator(mode="after")
    def _consistent(self, info: ValidationInfo) -> Scenario:
        latlon = (info.context or {}).get("latlon", {})
        problems = []
        seen: set[str] = set()
        w, h = self.region.width_km, self.region.height_km
        region = f"the region [0, {w:g}] x [0, {h:g}]"
        for k, uav in enumerate(self.uavs):
            if uav.id in seen:
                problems.append(f"uavs[{k}].id: duplicate UAV id {uav.id!r}")
            seen.add(uav.id)
            for field in ("start_km", "target_km"):
                x, y = getattr(uav, field)
                if not (0 <= x <= w and 0 <= y <= h):
                    where = ("uavs", k, field)
                    given = (f"{field.removesuffix('_km')}_latlon: {latlon[where]} is at "
                             f"{[x, y]} km," if where in latlon else f"{field}: {[x, y]} is")
                    problems.append(f"uavs[{k}].{given} outside {region}")
        for name, group in (("threats", self.threats), ("popup_threats", self.popup_threats)):
            for k, t in enumerate(group):
                x, y = t.center_km
                gap = math.hypot(max(0.0, -x, x - w), max(0.0, -y, y - h))
                if gap > t.radius_km:
                    where = (name, k, "center_km")
                    given = (f"center_latlon: {latlon[where]} (at {[x, y]} km)" if where in latlon
                             else f"center_km: {[x, y]}")
                    problems.append(f"{name}[{k}].{given} with radius_km {t.radius_km:g} "
                                    f"does not reach {region}")
        if self.planner.separation_km > max(w, h):
            problems.append(f"planner.separation_km: {self.planner.separation_km:g} is larger "
                            f"than {region}")
        gib = self.planner_memory_gib()
        if gib > MAX_PLANNER_GIB:
            problems.append(
                f"uavs: {len(self.uavs)} UAVs x {self.planner.ants} ants on "
                f"{self.region.n_nodes} mesh nodes need about {gib:.1f} GiB, more than "
                f"{MAX_PLANNER_GIB:g}; use fewer UAVs, ants or nodes"
            )
        n_threats = len(self.threats) + len(self.popup_threats)
        for k, upd in enumerate(self.threat_updates):
            if upd.threat >= n_threats:
                problems.append(f"threat_updates[{k}].threat: {upd.threat} names no threat "
                                f"(there are {n_threats})")
        if problems:
            raise ValueError("\n".join(problems))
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


#: The points of each list of the file that may be given in lat/lon.
_POINT_LISTS = {"uavs": Uav._POINTS, "threats": Threat._POINTS,
                "popup_threats": PopupThreat._POINTS}


def _points_to_km(data: dict) -> tuple[dict, dict]:
    """``data`` with every valid ``name_latlon`` (given without ``name_km``) replaced by
    ``name_km``, and ``{(list, index, "name_km"): [lat, lon]}`` of those replaced.

    Nothing is converted while the origin is not valid (its own error says why); a lat/lon
    that is not valid, or given next to its km form, is left for the model to report.
    """
    from .geodesy import to_local_km

    try:
        origin = Origin.model_validate(data.get("origin", {}))
    except ValidationError:
        return data, {}
    data, converted = dict(data), {}
    for group, names in _POINT_LISTS.items():
        items = data.get(group)
        if not isinstance(items, list):
            continue
        data[group] = items = [dict(it) if isinstance(it, dict) else it for it in items]
        for k, item in enumerate(items):
            for name in names if isinstance(item, dict) else ():
                km, ll = f"{name}_km", f"{name}_latlon"
                if item.get(ll) is None or item.get(km) is not None:
                    continue
                try:
                    lat, lon = _LATLON.validate_python(item[ll])
                except ValidationError:
                    continue
                del item[ll]
                item[km] = [round(float(v), LATLON_DECIMALS) + 0.0  # no -0.0
                            for v in to_local_km(lat, lon, origin)]
                converted[(group, k, km)] = [lat, lon]
    return data, converted


def _key(part) -> str:
    """A location part as the user would write it; odd keys quoted, so the line stays one."""
    if isinstance(part, int):
        return f"[{part}]"
    text = str(part)
    return text if text.isprintable() and text.strip() == text and text else json.dumps(text)


def _where(loc) -> str:
    return ".".join(_key(p) for p in loc).replace(".[", "[")


def _model_at(model: type[BaseModel] | None, loc) -> type[BaseModel] | None:
    """The model whose keys are found at ``loc`` inside ``model`` (list indices skipped)."""
    for part in loc:
        if model is None:
            return None
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        model = _model_in(field.annotation) if field is not None else None
    return model


def _model_in(annotation) -> type[BaseModel] | None:
    """The model class inside an annotation like ``list[Uav]`` or ``Origin | None``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _suggestions(errors: list[dict], model: type[BaseModel] | None) -> dict[tuple, str]:
    """For each unknown key, the nearest known key at its place, if one is near.

    A missing required field near an unknown key (``strat_km`` for ``start_km``) is the
    likelier meaning and goes first.
    """
    missing: dict[tuple, list[str]] = {}
    for e in errors:
        if e["type"] == "missing" and e["loc"] and isinstance(e["loc"][-1], str):
            missing.setdefault(tuple(e["loc"][:-1]), []).append(e["loc"][-1])
    out = {}
    for e in errors:
        if e["type"] != "extra_forbidden" or not isinstance(e["loc"][-1], str):
            continue
        parent, key = tuple(e["loc"][:-1]), e["loc"][-1]
        found = _model_at(model, parent)
        known = list(found.model_fields) if found is not None else []
        close = (difflib.get_close_matches(key, missing.get(parent, []), n=1)
                 or difflib.get_close_matches(key, known, n=1))
        if close:
            out[tuple(e["loc"])] = close[0]
    return out


def describe_errors(err: ValidationError, model: type[BaseModel] | None = None) -> list[str]:
    """One line per error: where (as a path of keys), what, and the value.

    ``model`` (the model validated) lets an unknown key suggest the nearest known one; a
    required field is then not reported missing when the unknown key is near it (or near
    its lat/lon form), nor when its lat/lon form was given instead.
    """
    errors = err.errors()
    suggested = _suggestions(errors, model)
    meant = {(*loc[:-1], name) for loc, name in suggested.items()}
    meant |= {(*loc[:-1], name.removesuffix("_latlon") + "_km") for loc, name in
              suggested.items() if name.endswith("_latlon")}
    lines = []
    for e in errors:
        loc, kind = tuple(e["loc"]), e["type"]
        where = _where(loc)
        if kind == "missing":
            name = loc[-1] if loc else None
            twin = name[:-3] + "_latlon" if isinstance(name, str) and name.endswith("_km") else ""
            given = e.get("input")
            if loc in meant or twin and isinstance(given, dict) and given.get(twin) is not None:
                continue
            if twin in getattr(_model_at(model, loc[:-1]), "model_fields", {}):
                lines.append(f"{where}: Field required (or give {twin})")
                continue
        if kind == "extra_forbidden":
            hint = f"; did you mean {suggested[loc]!r}?" if loc in suggested else ""
            lines.append(f"{where}: unknown key{hint}")
            continue
        value = e.get("input")
        for msg in e["msg"].removeprefix("Value error, ").splitlines():
            msg = " ".join(msg.split())
            if isinstance(value, dict) or not where:
                lines.append(f"{where}: {msg}" if where else msg)
                continue
            text = json.dumps(value, default=str)
            if len(text) > 60:
                text = text[:57] + "..."
            lines.append(f"{where}: {msg} (got {text})")
    return lines


def describe_error(err: ValidationError, model: type[BaseModel] | None = None) -> str:
    """The first line of :func:`describe_errors`."""
    return describe_errors(err, model)[0]


def parse_scenario(data: object, source: str = "scenario", max_errors: int = MAX_ERRORS
                   ) -> Scenario:
    """Validate a parsed YAML/JSON tree.

    Raises
    ------
    ScenarioError
        With one line per problem, each starting with ``source``: at most ``max_errors``,
        and then, if ``max_errors`` is above 1, a line saying how many more there are.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the scenario must be a mapping, got {type(data).__name__}")
    try:
        return Scenario.model_validate(data, context={})
    except ValidationError as err:
        lines = [f"{source}: {line}" for line in describe_errors(err, Scenario)]
        more = len(lines) - max_errors
        if more > 0:
            lines = lines[:max_errors]
            if max_errors > 1:
                lines.append(f"{source}: and {more} more error{'s' if more > 1 else ''}")
        raise ScenarioError("\n".join(lines)) from None


def _syntax_error(path: Path, kind: str, line: int | None, column: int | None,
                  what: str) -> ScenarioError:
    at = f" at line {line}, column {column}" if line is not None else ""
    return ScenarioError(f"{path}: not valid {kind}{at}: {' '.join(what.split())}")


def read_tree(path: str | Path) -> object:
    """Read a YAML or JSON file into plain Python data, with one-line errors.

    A syntax error names the line and column (1-based) where the parser stopped.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        reason = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise ScenarioError(f"{path}: cannot read file: {reason}") from None
    if path.suffix.lower() in (".json", ".geojson"):
        try:
            return json.loads(text)
        except json.JSONDecodeError as err:
            raise _syntax_error(path, "JSON", err.lineno, err.colno, err.msg) from None
        except RecursionError:
            raise _syntax_error(path, "JSON", None, None, "nested too deeply") from None
    try:
        return yaml.safe_load(text)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        what = err.problem or err.context or type(err).__name__
        raise _syntax_error(path, "YAML", mark.line + 1 if mark else None,
                            mark.column + 1 if mark else None, what) from None
    except yaml.YAMLError as err:
        raise _syntax_error(path, "YAML", None, None, str(err) or type(err).__name__) from None
    except RecursionError:
        raise _syntax_error(path, "YAML", None, None, "nested too deeply") from None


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
