"""Batch runs on Dask: sweep files, the item runner, the results folder and its summary.

A **sweep file** (YAML, or JSON with the same keys) names a base scenario or a random
scenario generator, a grid of planner values, seeds, and what each item runs::

    name: paper-parameters
    scenario: paper_three_uav        # a file relative to the sweep file, or a built-in name
    # generator: {region: {width_km: [40, 60], height_km: [50, 70]}, uavs: [2, 4], ...}
    run: plan                        # plan | mission
    grid:                            # a list sweeps the field, one value fixes it
      ants: [10, 20, 40]             # planner fields by name ...
      rho: [0.3, 0.7]
      simulation.dt_s: 1.0           # ... and simulation.* and cost.* fields
    seeds: 5                         # seeds 0..4, or a list: [1, 7, 42]

An **item** is one grid point with one seed. The seed is the planner's seed and, with a
generator, also the random scenario's. Items are numbered seed-major (all grid points of the
first seed, then of the next, the last grid key varying fastest); an item's ``item_id`` is a
hash of the scenario (or generator), ``run``, its grid values and its seed.

The **results folder** (``uavplan sweep ... --out results.parquet``)::

    results.parquet/
      _sweep.json                        manifest: sweep name, items, columns, fingerprint
      part-000000-<item_id>.parquet      one row per finished item, written atomically
      part-000001-<item_id>.parquet      (temporary files start with "." until renamed)

pyarrow and pandas (``pandas.read_parquet("results.parquet")``) read the folder as one
table; they skip names that start with ``_`` or ``.``. A run into a folder that holds the
same sweep skips the items that have a part and runs the rest, so a killed sweep resumes.
The columns are the item's (``item_id``, ``index``, ``run``, ``scenario``, ``seed``, one per
grid key), its outcome (``status``, ``error``, ``success``, ``eta_feasible``, ``eta_s``,
``team_cost``, ``exact_cost``, ``cost_ratio``, ``shared_nodes``, ``crossings``,
``min_separation_km``, ``replans``, ``arrival_s``, ``arrival_spread_s``, ``threat_flown``,
``arrived``, ``uavs``), which depends only on the item, and :data:`TIMING_COLUMNS`, which
depend on the machine. ``cost_ratio`` is the team's (pre-plan) cost over ``exact_cost``, the
sum of each UAV's exact optimum, a lower bound. A mission's ``eta_feasible`` means that all
UAVs arrived within :data:`SIMULTANEOUS_S` of one another.

Only the process that runs the sweep writes files, so the workers need no shared folder;
they need uavplan installed. ``uavplan sweep`` starts its local cluster with one numba
thread per worker process and :data:`LOCAL_CLUSTER_CONFIG`; workers of an existing
cluster are best started the same way (``NUMBA_NUM_THREADS=1 dask worker ADDRESS
--nthreads 1``, with ``distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_: null``
in their Dask config).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import io
import itertools
import json
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.dataset as pads
import pyarrow.parquet as pq
from pydantic import (
    AfterValidator,
    BeforeValidator,
    Field,
    TypeAdapter,
    ValidationError,
    model_validator,
)

from .generate import random_scenario
from .mesh import Mesh
from .planning import plan_team
from .results import TeamPlan, json_ready, write_atomic, write_json
from .scenario import (
    BUILTIN_SCENARIOS,
    Cost,
    InputModel,
    Planner,
    Region,
    Scenario,
    ScenarioError,
    Simulation,
    builtin_scenario,
    describe_error,
    load_scenario,
    parse_scenario,
    read_tree,
)

if TYPE_CHECKING:
    from distributed import Client

__all__ = [
    "Generator",
    "SweepFile",
    "Axis",
    "Item",
    "Sweep",
    "load_sweep",
    "parse_sweep",
    "run_item",
    "exact_cost",
    "result_schema",
    "ResultStore",
    "results_store",
    "pending_items",
    "run_items",
    "ClusterError",
    "Results",
    "read_results",
    "summarize",
    "summary_csv",
    "summary_markdown",
    "TIMING_COLUMNS",
    "SIMULTANEOUS_S",
]

FORMAT = "uavplan-sweep/1"
MANIFEST = "_sweep.json"
#: Columns that depend on the machine and its load, not on the item: compare runs without them.
TIMING_COLUMNS = ("plan_s", "replan_s", "item_s")
#: A mission's arrival is simultaneous when the arrival spread is at most this.
SIMULTANEOUS_S = 0.1

_PART = re.compile(r"^part-(\d+)-([0-9a-f]{16})\.parquet$")
_SECTIONS = {"planner": Planner, "simulation": Simulation, "cost": Cost}
_ARROW = {bool: pa.bool_(), int: pa.int64(), float: pa.float64(), str: pa.string()}


# -- the sweep file -----------------------------------------------------------------------------
def _one_or_two(v: object) -> object:
    return [v, v] if isinstance(v, int | float) and not isinstance(v, bool) else v


def _ordered(v: tuple) -> tuple:
    if v[0] > v[1]:
        raise ValueError(f"low {v[0]} is above high {v[1]}")
    return v


def _span(kind: Any) -> Any:
    """``[low, high]`` of ``kind`` (one value means both)."""
    return Annotated[tuple[kind, kind], BeforeValidator(_one_or_two), AfterValidator(_ordered)]


PositiveSpan = _span(Annotated[float, Field(gt=0)])
TimeSpan = _span(Annotated[float, Field(ge=0)])
CountSpan = _span(Annotated[int, Field(ge=0, le=1000)])
UavSpan = _span(Annotated[int, Field(ge=1, le=1000)])


class RegionSpan(InputModel):
    """Ranges of the region's size; the mesh spacing is fixed."""

    width_km: PositiveSpan = (60.0, 60.0)
    height_km: PositiveSpan = (70.0, 70.0)
    spacing_km: float = Field(1.0, gt=0)

    @model_validator(mode="after")
    def _fits(self) -> RegionSpan:
        for name in ("width_km", "height_km"):
            if getattr(self, name)[0] < 4 * self.spacing_km:
                raise ValueError(f"{name} must be at least 4 * spacing_km ({self.spacing_km})")
        Region(width_km=self.width_km[1], height_km=self.height_km[1],
               spacing_km=self.spacing_km)
        return self


class Generator(InputModel):
    """Ranges ``[low, high]`` (or one value) for :func:`uavplan.generate.random_scenario`.

    ``speed_mps`` is every UAV's speed range; ``cost``, ``planner`` and ``simulation`` are
    the scenario's blocks (the grid changes them per item).
    """

    region: RegionSpan = RegionSpan()
    uavs: UavSpan = (2, 5)
    threats: CountSpan = (4, 8)
    radius_km: PositiveSpan = (4.0, 10.0)
    popups: CountSpan = (0, 0)
    popup_time_s: TimeSpan = (10.0, 60.0)
    speed_mps: PositiveSpan = (200.0, 300.0)
    cost: Cost = Cost()
    planner: Planner = Planner()
    simulation: Simulation = Simulation()


def _seed_list(v: object) -> object:
    if isinstance(v, int) and not isinstance(v, bool):
        if not 1 <= v <= 1_000_000:
            raise ValueError("a number of seeds must be in 1..1000000")
        return list(range(v))
    return v


def _unique(v: list) -> list:
    if len(set(v)) < len(v):
        raise ValueError("seeds repeat")
    return v


class SweepFile(InputModel):
    """A sweep file as written; :func:`parse_sweep` resolves it into a :class:`Sweep`."""

    name: str = "sweep"
    description: str = ""
    scenario: str | None = Field(None, min_length=1)
    generator: Generator | None = None
    run: Literal["plan", "mission"] = "plan"
    grid: dict[str, Any] = {}
    seeds: Annotated[
        list[Annotated[int, Field(ge=0, le=2**63 - 1)]],
        BeforeValidator(_seed_list),
        AfterValidator(_unique),
        Field(min_length=1),
    ] = [0]

    @model_validator(mode="after")
    def _one_source(self) -> SweepFile:
        if (self.scenario is None) == (self.generator is None):
            raise ValueError("give either scenario (a file or built-in name) or generator")
        return self


@dataclass(frozen=True)
class Axis:
    """One grid key: its result column, the scenario block and field it sets, its values."""

    column: str
    section: str
    field: str
    values: tuple


@dataclass(frozen=True)
class Item:
    """One run of a sweep: its position, its id, its seed and its grid values."""

    index: int
    item_id: str
    seed: int
    params: dict


def _digest(data: object) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


def _generated(gen: Generator, seed: int) -> Scenario:
    """The generator's random scenario for ``seed``."""
    rng = np.random.default_rng([seed, 1])  # its own stream: random_scenario draws from seed
    h = gen.region.spacing_km
    width, height = (round(float(rng.uniform(*span)) / h) * h
                     for span in (gen.region.width_km, gen.region.height_km))
    sc = random_scenario(
        seed, width_km=width, height_km=height, spacing_km=h, uavs=gen.uavs,
        threats=gen.threats, radius_km=gen.radius_km, popups=gen.popups,
        popup_time_s=gen.popup_time_s, speed_mps=gen.speed_mps,
        planner=gen.planner.model_dump(mode="json"),
    )
    data = sc.model_dump(mode="json")
    data.update(cost=gen.cost.model_dump(mode="json"),
                simulation=gen.simulation.model_dump(mode="json"))
    return parse_scenario(data, data["name"])


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: its items in a fixed order, and the scenario of each."""

    name: str
    run: str
    axes: tuple[Axis, ...]
    seeds: tuple[int, ...]
    scenario: Scenario | None
    generator: Generator | None

    @property
    def params(self) -> list[str]:
        """The result columns of the grid keys."""
        return [a.column for a in self.axes]

    def source_key(self) -> str:
        """A hash of the base scenario or of the generator."""
        src = self.scenario if self.scenario is not None else self.generator
        return _digest({"format": FORMAT, "kind": type(src).__name__,
                        "data": src.model_dump(mode="json")})

    def items(self) -> list[Item]:
        """All items, seed-major, the last grid key varying fastest."""
        return list(self._items)

    @functools.cached_property
    def _items(self) -> tuple[Item, ...]:
        key = self.source_key()
        grid = list(itertools.product(*(a.values for a in self.axes)))
        out = []
        for seed in self.seeds:
            for values in grid:
                params = dict(zip(self.params, values, strict=True))
                item_id = _digest({"format": FORMAT, "source": key, "run": self.run,
                                   "params": params, "seed": seed})
                out.append(Item(len(out), item_id, seed, params))
        return tuple(out)

    def sharing(self) -> int:
        """How many items share one mesh and its exact bound (at most; fewer with --limit).

        A mesh serves the seeds of a base scenario and the grid points that leave its edge
        costs alone: not those of ``cost`` fields, nor of the turn rule, which sets how far
        the keep-out margin reaches (see :meth:`Mesh.from_scenario`).
        """
        per_mesh = len(self.seeds) if self.scenario is not None else 1
        for a in self.axes:
            if a.section != "cost" and (a.section, a.field) != ("planner", "max_turn_deg"):
                per_mesh *= len(a.values)
        return per_mesh

    def fingerprint(self) -> str:
        """A hash of every item id in order: two sweeps with one fingerprint are the same."""
        return _digest([self.params, [it.item_id for it in self.items()]])

    def base_scenario(self, seed: int) -> Scenario:
        """The scenario the items of ``seed`` change (the generator's for that seed)."""
        return self.scenario if self.scenario is not None else _generated(self.generator, seed)

    def scenario_data(self, base: Scenario, item: Item) -> dict:
        """The item's scenario as plain data (validated by the item runner)."""
        data = base.model_dump(mode="json")
        data["planner"]["seed"] = item.seed
        for a in self.axes:
            data[a.section][a.field] = item.params[a.column]
        return data


def _check_value(model: type[InputModel], base: InputModel, name: str, value: object) -> object:
    """One grid value as ``model`` stores it; a ValidationError if the value itself is bad.

    A value that is fine alone but not with the base's other fields (``tau_min`` above the
    base ``tau_max``) passes: the items that combine it so fail and record why.
    """
    try:
        return getattr(model.model_validate({**base.model_dump(), name: value}), name)
    except ValidationError as err:
        if err.errors()[0]["loc"][:1] == (name,):
            raise
    return TypeAdapter(model.model_fields[name].annotation).validate_python(value)


def _axis(key: str, raw: object, bases: dict[str, InputModel], source: str) -> Axis:
    section, _, name = key.rpartition(".")
    section = section or "planner"
    where = f"{source}: grid.{key}"
    model = _SECTIONS.get(section)
    if model is None:
        raise ScenarioError(f"{where}: only planner, simulation.* and cost.* fields can be swept")
    if name not in model.model_fields:
        raise ScenarioError(f"{where}: unknown {section} field "
                            f"(one of {', '.join(model.model_fields)})")
    if (section, name) == ("planner", "seed"):
        raise ScenarioError(f"{where}: set seeds instead")
    raw_values = raw if isinstance(raw, list) else [raw]
    if not raw_values:
        raise ScenarioError(f"{where}: needs at least one value")
    values = []
    for k, v in enumerate(raw_values):
        if v is not None and not isinstance(v, str | int | float | bool):
            raise ScenarioError(f"{where}[{k}]: must be a number, string, true/false or null "
                                f"(got {type(v).__name__})")
        try:
            values.append(_check_value(model, bases[section], name, v))
        except ValidationError as err:
            raise ScenarioError(f"{where}[{k}]" + describe_error(err)[len(name):]) from None
    if len({json.dumps(v) for v in values}) < len(values):
        raise ScenarioError(f"{where}: values repeat")
    kinds = {type(v) for v in values if v is not None}
    if len(kinds) > 1 and kinds != {int, float}:
        raise ScenarioError(f"{where}: values of different kinds")
    column = name if section == "planner" else key
    return Axis(column, section, name, tuple(values))


def parse_sweep(data: object, source: str = "sweep", base_dir: str | Path = ".") -> Sweep:
    """Validate a parsed sweep file; raise :class:`ScenarioError` with one line.

    ``scenario`` is looked up as a file relative to ``base_dir`` first, then as a built-in.
    """
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: the sweep must be a mapping, got {type(data).__name__}")
    try:
        spec = SweepFile.model_validate(data)
    except ValidationError as err:
        raise ScenarioError(f"{source}: {describe_error(err)}") from None
    scenario = None
    if spec.scenario is not None:
        path = Path(base_dir) / spec.scenario
        if path.exists():
            scenario = load_scenario(path)
        elif spec.scenario in BUILTIN_SCENARIOS:
            scenario = builtin_scenario(spec.scenario)
        else:
            raise ScenarioError(f"{source}: scenario: no file {path} and no built-in scenario "
                                f"{spec.scenario!r} ({', '.join(BUILTIN_SCENARIOS)})")
    holder = scenario if scenario is not None else spec.generator
    bases = {s: getattr(holder, s) for s in _SECTIONS}
    axes = tuple(_axis(k, v, bases, source) for k, v in spec.grid.items())
    columns = [a.column for a in axes]
    if len(set(columns)) < len(columns):
        raise ScenarioError(f"{source}: grid: a field appears twice")
    return Sweep(spec.name, spec.run, axes, tuple(spec.seeds), scenario, spec.generator)


def load_sweep(path: str | Path) -> Sweep:
    """Load and validate a sweep file (YAML or JSON)."""
    path = Path(path)
    return parse_sweep(read_tree(path), str(path), path.parent)


# -- one item -------------------------------------------------------------------------------------
#: The outcome columns of a result row, after the item's own.
_OUTCOME = [
    ("status", pa.string()), ("error", pa.string()), ("success", pa.bool_()),
    ("eta_feasible", pa.bool_()), ("eta_s", pa.float64()), ("team_cost", pa.float64()),
    ("exact_cost", pa.float64()), ("cost_ratio", pa.float64()), ("shared_nodes", pa.int64()),
    ("crossings", pa.int64()), ("min_separation_km", pa.float64()), ("replans", pa.int64()),
    ("arrival_s", pa.float64()), ("arrival_spread_s", pa.float64()),
    ("threat_flown", pa.float64()), ("arrived", pa.int64()), ("uavs", pa.int64()),
    *[(c, pa.float64()) for c in TIMING_COLUMNS],
]


def _team_cost(plan: TeamPlan) -> float | None:
    costs = [u.chosen.cost for u in plan.uavs if u.chosen is not None]
    return float(sum(costs)) if len(costs) == len(plan.uavs) else None


def _plan_outcome(plan: TeamPlan) -> dict:
    cost = _team_cost(plan)
    return {
        "status": plan.status, "success": plan.status == "ok",
        "eta_feasible": plan.eta_s is not None and cost is not None, "eta_s": plan.eta_s,
        "team_cost": cost, "shared_nodes": plan.shared_nodes,
        "crossings": plan.crossings, "min_separation_km": plan.min_separation_km,
        "uavs": len(plan.uavs), "plan_s": plan.plan_s,
    }


def _mission_outcome(scenario: Scenario, mesh: Mesh) -> dict:
    from .mission import simulate

    mission = simulate(scenario, mesh=mesh)
    arrivals = [u.arrival_s for u in mission.uavs if u.arrival_s is not None]
    all_arrived = len(arrivals) == len(mission.uavs)
    return {
        **_plan_outcome(mission.plans[0].plan),
        "status": mission.status, "success": mission.status == "ok",
        "eta_feasible": all_arrived and mission.arrival_spread_s <= SIMULTANEOUS_S,
        "min_separation_km": mission.min_separation_km, "replans": mission.replans,
        "arrival_s": max(arrivals, default=None), "arrival_spread_s": mission.arrival_spread_s,
        "threat_flown": sum(u.threat_flown for u in mission.uavs), "arrived": len(arrivals),
        "replan_s": sum(e.compute_s or 0.0 for e in mission.events if e.kind == "replan"),
    }


def _row(item: Item, run: str, scenario: str | None, exact_cost: float | None) -> dict:
    return {"item_id": item.item_id, "index": item.index, "run": run, "scenario": scenario,
            "seed": item.seed, **item.params, **dict.fromkeys(c for c, _ in _OUTCOME),
            "exact_cost": exact_cost}


def _error_row(item: Item, run: str, scenario: str | None, exc: BaseException) -> dict:
    text = str(exc).strip().splitlines()
    error = f"{type(exc).__name__}: {text[0] if text else ''}".strip()[:500]
    return {**_row(item, run, scenario, None), "status": "error", "error": error,
            "success": False, "eta_feasible": False}


_HERE = object()


def run_item(item: Item, run: str, data: dict, mesh: Mesh | None = None,
             bound: float | None | object = _HERE) -> dict:
    """Run one item (a team plan or a whole mission) and return its result row.

    Never raises: an exception becomes the row's ``error``. ``mesh`` is the scenario's mesh
    with its edge costs (read only, shared by the items of one worker: a mission flies on
    a copy; built here when omitted); ``bound`` is :func:`exact_cost` of ``data``, computed
    here when omitted.
    """
    t0 = time.perf_counter()
    try:
        scenario = parse_scenario(data, f"item {item.index}")
        if mesh is None:
            mesh = Mesh.from_scenario(scenario)
        if bound is _HERE:
            bound = exact_cost(data, mesh)
        if run == "plan":
            outcome = _plan_outcome(plan_team(scenario, mesh))
        else:
            outcome = _mission_outcome(scenario, mesh)
        row = {**_row(item, run, scenario.name, bound), **outcome}
        if row["team_cost"] is not None and bound:
            row["cost_ratio"] = row["team_cost"] / bound
    except Exception as exc:  # an item's failure is a result, not the sweep's end
        row = _error_row(item, run, data.get("name"), exc)
    row["item_s"] = time.perf_counter() - t0
    return json_ready(row)


def exact_cost(data: dict, mesh: Mesh | None = None) -> float | None:
    """The exact planner's team cost for an item's scenario data: ``cost_ratio``'s bound.

    It depends only on the item's world (region, cost, threats, UAVs) and turn rule.
    """
    scenario = _reference(data)
    return _team_cost(plan_team(scenario, mesh or Mesh.from_scenario(scenario),
                                algorithm="exact"))


def _reference(data: dict) -> Scenario:
    """The item's world with default planner settings but its turn rule: what the mesh and
    the exact bound depend on."""
    ref = {**data, "planner": {"max_turn_deg": data["planner"]["max_turn_deg"]}}
    return parse_scenario(ref, data.get("name", "scenario"))


# -- the results folder ---------------------------------------------------------------------------
def result_schema(sweep: Sweep) -> pa.Schema:
    """The columns of a sweep's results."""
    params = []
    for a in sweep.axes:
        kinds = {type(v) for v in a.values if v is not None}
        kind = float if kinds == {int, float} else next(iter(kinds), None)
        params.append((a.column, _ARROW[kind] if kind else pa.null()))
    fields = [("item_id", pa.string()), ("index", pa.int64()), ("run", pa.string()),
              ("scenario", pa.string()), ("seed", pa.int64()), *params, *_OUTCOME]
    meta = {"format": FORMAT, "sweep": sweep.name, "params": sweep.params}
    return pa.schema(fields, metadata={"uavplan": json.dumps(meta)})


class ResultStore:
    """A results folder: the manifest ``_sweep.json`` and one parquet part per item.

    Made by :func:`results_store`, which checks the folder; nothing is written before
    :meth:`create`.
    """

    def __init__(self, path: Path, sweep: Sweep, reset: bool) -> None:
        self.path = path
        self.sweep = sweep
        self.reset = reset

    @functools.cached_property
    def schema(self) -> pa.Schema:
        return result_schema(self.sweep)

    def done_ids(self) -> set[str]:
        """Ids of the items that have a part (none when the folder is to be reset)."""
        if self.reset or not self.path.is_dir():
            return set()
        return {m.group(2) for p in self.path.iterdir() if (m := _PART.match(p.name))}

    def create(self) -> None:
        """Make the folder and its manifest; drop old parts when resetting."""
        self.path.mkdir(exist_ok=True)
        for p in self.path.iterdir():
            stale = p.name.startswith(".part-") and p.name.endswith(".tmp")
            if stale or (self.reset and (_PART.match(p.name) or p.name == MANIFEST)):
                p.unlink()
        self.reset = False
        manifest = {"format": FORMAT, "name": self.sweep.name, "run": self.sweep.run,
                    "items": len(self.sweep.items()), "params": self.sweep.params,
                    "fingerprint": self.sweep.fingerprint()}
        write_json(self.path / MANIFEST, manifest)

    def write(self, row: dict) -> None:
        """Add one item's row as its own part, atomically."""
        buf = pa.BufferOutputStream()
        pq.write_table(pa.Table.from_pylist([row], schema=self.schema), buf)
        name = f"part-{row['index']:06d}-{row['item_id']}.parquet"
        write_atomic(self.path / name, buf.getvalue().to_pybytes())


def _manifest(path: Path) -> dict | None:
    try:
        data = json.loads((path / MANIFEST).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as err:
        raise ScenarioError(f"{path / MANIFEST}: cannot read: {err}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ScenarioError(f"{path / MANIFEST}: not a {FORMAT} manifest")
    return data


def results_store(path: str | Path, sweep: Sweep, *, force: bool = False) -> ResultStore:
    """Check that ``path`` can hold ``sweep``'s results: new, empty, or the same sweep's.

    With ``force`` a folder of another sweep's results is emptied (by :meth:`create`).
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ScenarioError(f"{path} is a file, not a results folder")
    if not path.exists():
        if not path.parent.is_dir():
            raise ScenarioError(f"folder {path.parent} does not exist")
        return ResultStore(path, sweep, reset=False)
    manifest = _manifest(path)
    if manifest is None:
        if any(path.iterdir()):
            raise ScenarioError(f"{path} is not empty and holds no sweep results")
        return ResultStore(path, sweep, reset=False)
    if manifest.get("fingerprint") == sweep.fingerprint():
        return ResultStore(path, sweep, reset=force)
    if not force:
        raise ScenarioError(f"{path} holds the results of another sweep "
                            f"({manifest.get('name')!r}); pass --force to start over")
    return ResultStore(path, sweep, reset=True)


def pending_items(sweep: Sweep, store: ResultStore, limit: int | None = None) -> list[Item]:
    """The first ``limit`` items (all by default) that have no result yet, in order."""
    done = store.done_ids()
    return [it for it in sweep.items()[:limit] if it.item_id not in done]


# -- running on Dask ------------------------------------------------------------------------------
#: The Dask settings of the local clusters ``uavplan sweep`` starts. The processes are the
#: parallelism, and the workers run without Dask's sampling profiler (it costs a few per
#: cent of every item) and with glibc's own malloc thresholds: Dask sets
#: ``MALLOC_TRIM_THRESHOLD_=65536`` in its workers, which turns off glibc's dynamic mmap
#: threshold (mallopt(3)), so that every array of more than 128 KiB (a mesh's edge costs,
#: a search's tables) is mapped afresh, and a mission runs about 20% slower.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


class ClusterError(RuntimeError):
    """The cluster lost tasks (a scheduler gone, say); finished items are kept."""


@dataclass
class _World:
    """What the items of one scenario world share, as Dask futures: the scattered mesh
    and the exact bound."""

    mesh: object
    bound: object
    open_items: int = 0


def _world_key(data: dict) -> str:
    """What the mesh and the exact bound depend on (see :func:`_reference`)."""
    return _digest({**{k: data[k] for k in ("region", "cost", "threats", "uavs")},
                    "max_turn_deg": data["planner"]["max_turn_deg"]})


def run_items(client: Client, sweep: Sweep, items: list[Item],
              store: ResultStore) -> Iterator[dict]:
    """Run ``items`` on ``client``'s cluster; write and yield each row as it finishes.

    The mesh of each scenario, edge costs included, is built here once, scattered to the
    workers and shared by its items (a mission flies on a copy, as it changes it). The
    exact team cost, the bound of ``cost_ratio``, is one task per scenario (its turn rule
    included: the mesh's keep-out margin depends on it), on the shared mesh.
    Where a scenario has one item only (random scenarios without a grid), that item builds
    its mesh and bound itself: one task per item. The client is the caller's: this uses it
    and cancels only its own tasks if the run stops early.
    """
    from distributed import as_completed

    store.create()
    per_mesh = sweep.sharing()
    worlds: dict[str, _World] = {}
    pending: dict = {}  # future -> (item, world key, scenario name)
    # results come with the futures: no round trip per item to fetch them
    finished = as_completed(loop=client.loop, with_results=True, raise_errors=False)

    def rows(block: bool) -> Iterator[dict]:
        for fut, result in finished.next_batch(block=block):
            item, key, name = pending.pop(fut)
            if fut.status == "finished":
                row = result
            elif fut.status == "error":  # its worker died, or its exact bound raised
                row = json_ready(_error_row(item, sweep.run, name, result[1]))
            else:
                raise ClusterError(f"the cluster lost item {item.index} ({fut.status}); "
                                   "run the sweep again to continue")
            world = worlds.get(key)
            if world is not None:
                world.open_items -= 1
                if world.open_items == 0:
                    del worlds[key]  # releases its mesh and bound on the cluster
            store.write(row)
            yield row

    try:
        for seed, group in itertools.groupby(items, key=lambda it: it.seed):
            try:
                base = sweep.base_scenario(seed)
            except ScenarioError as exc:  # a random scenario that cannot be used
                for item in group:
                    row = json_ready(_error_row(item, sweep.run, None, exc))
                    store.write(row)
                    yield row
                continue
            for item in group:
                data = sweep.scenario_data(base, item)
                key = _world_key(data)
                world = worlds.get(key)
                if world is None:
                    mesh = bound = None
                    if per_mesh > 1:
                        # a key of its own: a hashed one may still be being released by
                        # an earlier run on the same client
                        mesh = client.scatter(Mesh.from_scenario(_reference(data)),
                                              broadcast=True, hash=False)
                        bound = client.submit(exact_cost, data, mesh, pure=False)
                    world = worlds[key] = _World(mesh, bound)
                args = [item, sweep.run, data, world.mesh]
                if world.bound is not None:
                    args.append(world.bound)
                fut = client.submit(run_item, *args, pure=False)
                world.open_items += 1
                pending[fut] = (item, key, data["name"])
                finished.add(fut)
            yield from rows(block=False)
        while pending:
            yield from rows(block=True)
    finally:
        if pending:
            client.cancel(list(pending))


# -- reading and summarizing ----------------------------------------------------------------------
@dataclass(frozen=True)
class Results:
    """A results folder read back: the rows in item order, the grid columns and the size."""

    table: pa.Table
    params: list[str]
    name: str
    items: int


def read_results(path: str | Path) -> Results:
    """Read a results folder written by ``uavplan sweep``."""
    path = Path(path)
    if not path.is_dir():
        raise ScenarioError(f"{path}: no such results folder")
    manifest = _manifest(path)
    if manifest is None:
        raise ScenarioError(f"{path}: not a sweep results folder (no {MANIFEST})")
    parts = sorted(str(p) for p in path.iterdir() if _PART.match(p.name))
    if not parts:
        raise ScenarioError(f"{path}: no finished items yet")
    table = pads.dataset(parts, format="parquet").to_table().sort_by("index")
    return Results(table, list(manifest["params"]), manifest["name"], int(manifest["items"]))


def _mean(values: list) -> float | None:
    v = [float(x) for x in values if x is not None]
    return float(np.mean(v)) if v else None


def _max(values: list) -> float | None:
    v = [float(x) for x in values if x is not None]
    return max(v) if v else None


def _median(values: list) -> float | None:
    v = [float(x) for x in values if x is not None]
    return float(np.median(v)) if v else None


#: Summary columns: (name, result column, aggregate over the items of one setting).
SUMMARY = (
    ("success_rate", "success", _mean),
    ("cost_ratio_mean", "cost_ratio", _mean),
    ("cost_ratio_max", "cost_ratio", _max),
    ("shared_nodes_mean", "shared_nodes", _mean),
    ("eta_feasible_rate", "eta_feasible", _mean),
    ("replans_mean", "replans", _mean),
    ("arrival_spread_s_max", "arrival_spread_s", _max),
    ("plan_s_median", "plan_s", _median),
)


def summarize(results: Results, by: list[str] | None = None) -> list[dict]:
    """One row per setting of the ``by`` columns (all grid columns by default), in grid order.

    Each row has the setting, ``items``, ``errors`` and the :data:`SUMMARY` columns; a
    summary column with no value in any row (``replans`` of plan sweeps) is left out.
    """
    by = results.params if by is None else by
    rows = results.table.to_pylist()
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r[c] for c in by), []).append(r)
    out = []
    for setting, members in groups.items():
        row = dict(zip(by, setting, strict=True))
        row["items"] = len(members)
        row["errors"] = sum(m["error"] is not None for m in members)
        for name, column, agg in SUMMARY:
            row[name] = agg([m[column] for m in members])
        out.append(row)
    empty = [name for name, _, _ in SUMMARY if all(r[name] is None for r in out)]
    return [{k: v for k, v in r.items() if k not in empty} for r in out]


def _cell(value: object) -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def summary_csv(rows: list[dict]) -> str:
    """The summary as CSV (full precision, empty cells for no value)."""
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buf.getvalue()


def summary_markdown(rows: list[dict], title: str) -> str:
    """The summary as a Markdown table (4 significant digits)."""
    cols = list(rows[0])
    lines = [f"# {title}", "", "| " + " | ".join(cols) + " |",
             "|" + "|".join("---" if isinstance(rows[0][c], str) else "---:" for c in cols) + "|"]
    lines += ["| " + " | ".join(_cell(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"
