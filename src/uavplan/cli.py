"""The ``uavplan`` command line (typer). The only module that prints."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.table import Table

from .scenario import BUILTIN_SCENARIOS, Scenario, ScenarioError, load_scenario

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Coordinated multi-UAV trajectory planning and replanning (Max-Min ACO).",
)
out = Console(highlight=False)
err = Console(stderr=True, highlight=False)


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def _fail(message: str) -> None:
    err.print(f"[bold red]error:[/] {message}", markup=True, soft_wrap=True)
    raise typer.Exit(2)


def _guard(fn):
    """Turn the project's own validation errors into one line and exit status 2."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except (ScenarioError, UsageError) as e:
            _fail(str(e))

    return wrapper


def _set_threads(threads: int | None) -> None:
    if threads is not None:
        import numba

        if not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
            raise UsageError(
                f"--threads: {threads} is outside 1..{numba.config.NUMBA_NUM_THREADS}"
            )
        numba.set_num_threads(threads)


def _check_out(path: Path, force: bool) -> None:
    if path.exists() and not force:
        raise UsageError(f"--out: {path} exists; pass --force to replace it")
    if path.exists() and path.is_dir():
        raise UsageError(f"--out: {path} is a directory")
    if not path.parent.exists():
        raise UsageError(f"--out: folder {path.parent} does not exist")


def _load(path: str) -> Scenario:
    scenario = load_scenario(path)
    for w in scenario.warnings():
        err.print(f"warning: {w}")
    return scenario


def _with_planner(scenario: Scenario, **changes) -> Scenario:
    """The scenario with some planner fields replaced, validated like the file."""
    from .scenario import parse_scenario

    changes = {k: v for k, v in changes.items() if v is not None}
    if not changes:
        return scenario
    data = scenario.model_dump(mode="json")
    data["planner"].update(changes)
    try:
        return parse_scenario(data, "options")
    except ScenarioError as e:
        raise UsageError(str(e).replace("options: planner.", "--").replace("_", "-")) from None


def _fmt(x, spec=".1f") -> str:
    return "-" if x is None else format(x, spec)


def print_plan(plan, console: Console = out) -> None:
    """A short table of a team plan."""
    table = Table(title=f"{plan.scenario} — {plan.planner}, seed {plan.seed}")
    for col in ("UAV", "status", "length km", "flown km", "cost", "speed m/s", "arrival s",
                "turn r km"):
        table.add_column(col, justify="left" if col in ("UAV", "status") else "right")
    for u in plan.uavs:
        c = u.chosen
        table.add_row(
            u.id, u.status, _fmt(c.length_km if c else None, ".2f"),
            _fmt(u.trajectory.length_km if u.trajectory else None, ".2f"),
            _fmt(c.cost if c else None, ".3f"), _fmt(u.speed_mps), _fmt(u.arrival_s),
            _fmt(u.trajectory.min_radius_km if u.trajectory else None, ".2f"),
        )
    console.print(table)
    console.print(
        f"team ETA: {_fmt(plan.eta_s)} s   status: {plan.status}   shared nodes: "
        f"{plan.shared_nodes}   crossings: {plan.crossings}   min separation: "
        f"{_fmt(plan.min_separation_km, '.2f')} km   plan time: {plan.plan_s * 1000:.0f} ms"
    )
    for a, b, k in plan.conflict_pairs:
        console.print(f"conflict: {a} and {b} share {k} node(s)")
    for note in plan.notes:
        console.print(f"note: {note}")
    if plan.eta_s is None and plan.status == "no_simultaneous_arrival":
        for u in plan.uavs:
            w = ", ".join(f"[{a:.1f}, {b:.1f}]" for a, b in u.windows_s)
            console.print(f"{u.id} can arrive in {w} s")


Algorithm = Annotated[
    str | None,
    typer.Option("--algorithm", "-a", help="aco, exact, prioritized or ant-system."),
]
Seed = Annotated[int | None, typer.Option("--seed", help="Random seed (default: the scenario's).")]
Threads = Annotated[int | None, typer.Option("--threads", help="Threads for the colonies.")]
Force = Annotated[bool, typer.Option("--force", help="Replace an existing output file.")]
TimeLimit = Annotated[
    float | None, typer.Option("--time-limit", help="Planning deadline in seconds.")
]


@app.command()
@_guard
def plan(
    scenario: Annotated[str, typer.Argument(help="Scenario file (YAML or JSON).")],
    out_path: Annotated[Path, typer.Option("--out", "-o", help="Result JSON to write.")] = Path(
        "result.json"
    ),
    seed: Seed = None,
    algorithm: Algorithm = None,
    time_limit: TimeLimit = None,
    threads: Threads = None,
    force: Force = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing.")] = False,
) -> None:
    """Plan the team once (pre-planning) and write SPEC §9's result.json."""
    from .planning import plan_team
    from .results import write_json

    sc = _with_planner(_load(scenario), seed=seed, algorithm=algorithm, time_limit_s=time_limit)
    _check_out(out_path, force)
    _set_threads(threads)
    result = plan_team(sc)
    write_json(out_path, result.to_dict())
    if not quiet:
        print_plan(result)
        out.print(f"wrote {out_path}")


@app.command()
@_guard
def schema() -> None:
    """Print the JSON Schema of scenario files."""
    print(json.dumps(Scenario.model_json_schema(), indent=2))


def print_mission(mission, console: Console = out) -> None:
    """The mission timeline and its summary numbers."""
    table = Table(title=f"mission {mission.scenario.name} — seed {mission.seed}")
    for col in ("t s", "event", "UAV", "threat", "ETA s", "compute ms", "detail"):
        table.add_column(col, justify="right" if col in ("t s", "ETA s", "compute ms") else "left")
    for e in mission.events:
        table.add_row(
            f"{e.t_s:.2f}", e.kind, e.uav or "", "" if e.threat is None else str(e.threat),
            _fmt(e.eta_s), _fmt(None if e.compute_s is None else e.compute_s * 1000),
            e.detail,
        )
    console.print(table)
    for u in mission.uavs:
        console.print(
            f"{u['id']}: {u['status']} at {_fmt(u['arrival_s'], '.2f')} s, threat flown "
            f"{u['threat_flown']:.3f}, smallest turn radius "
            f"{_fmt(u['min_turn_radius_km'], '.2f')} km"
        )
    console.print(
        f"replans: {mission.replans}   arrival spread: {_fmt(mission.arrival_spread_s, '.3f')} s"
        f"   closest approach: {_fmt(mission.min_separation_km, '.2f')} km   status: "
        f"{mission.status}   simulated in {mission.simulate_s:.2f} s"
    )


def _run_mission(sc: Scenario, out_dir: Path, quiet: bool):
    from .mission import simulate
    from .results import write_json

    mission = simulate(sc)
    write_json(out_dir / "mission.json", mission.to_dict())
    if not quiet:
        print_mission(mission)
        out.print(f"wrote {out_dir / 'mission.json'}")
    return mission


@app.command()
@_guard
def simulate(
    scenario: Annotated[str, typer.Argument(help="Scenario file (YAML or JSON).")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Folder for mission.json.")] = Path(
        "mission"
    ),
    seed: Seed = None,
    algorithm: Algorithm = None,
    threads: Threads = None,
    force: Force = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing.")] = False,
) -> None:
    """Fly the mission: pre-plan, sense pop-ups, replan, arrive; write DIR/mission.json."""
    sc = _with_planner(_load(scenario), seed=seed, algorithm=algorithm)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out: {out_dir} is not a folder")
    _check_out(out_dir / "mission.json", force)
    _set_threads(threads)
    out_dir.mkdir(parents=True, exist_ok=True)
    _run_mission(sc, out_dir, quiet)


@app.command()
@_guard
def demo(
    out_dir: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for the demo's files (replaced).")
    ] = Path("uavplan-demo"),
) -> None:
    """Fly the paper's three-UAV mission (pre-plan, two pop-ups, replanning, arrival)."""
    from .scenario import builtin_scenario

    sc = builtin_scenario("paper_three_uav")
    out_dir.mkdir(parents=True, exist_ok=True)
    _run_mission(sc, out_dir, quiet=False)


@app.command("scenarios")
def list_scenarios() -> None:
    """List the built-in scenarios (usable by name wherever a scenario file is asked)."""
    for name in BUILTIN_SCENARIOS:
        print(name)


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
