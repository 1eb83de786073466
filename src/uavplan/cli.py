"""The ``uavplan`` command line (typer). The only module that prints."""

from __future__ import annotations

import contextlib
import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from .planners import PLANNER_NAMES
from .scenario import BUILTIN_SCENARIOS, Scenario, ScenarioError, load_scenario

# plain help (click's): rich's help shows flags as taking a <bool> and reads [...] in help
# texts as markup
app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Coordinated multi-UAV trajectory planning and replanning (Max-Min ACO).",
)
# what is printed comes from files and users: no markup, no :emoji: codes, no highlighting
out = Console(highlight=False, markup=False, emoji=False)
err = Console(stderr=True, highlight=False, markup=False, emoji=False)


class UsageError(Exception):
    """Bad input: reported as one line, exit status 2."""


def _fail(message: str, status: int = 2) -> None:
    """Print each line of ``message`` as an ``error:`` line and exit with ``status``."""
    for line in message.splitlines() or [""]:
        err.print(f"[bold red]error:[/] {escape(line)}", markup=True, soft_wrap=True)
    raise typer.Exit(status)


def _warn(text: str) -> None:
    err.print(f"warning: {text}", soft_wrap=True)


def _version(value: bool) -> None:
    if value:
        from importlib.metadata import version

        print(f"uavplan {version('uavplan')}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[bool, typer.Option(
        "--version", callback=_version, is_eager=True, help="Print the version and exit.")
    ] = False,
) -> None:
    """The options before the command (the app's help is the Typer's)."""


def _guard(fn):
    """Turn the project's own validation errors into one line and exit status 2; say when
    kernels compile (unless ``--quiet``)."""
    import functools

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        try:
            with _compile_notice(kwargs.get("quiet", False)):
                return fn(*args, **kwargs)
        except (ScenarioError, UsageError) as e:
            _fail(str(e))
        except OSError as e:  # an output folder that cannot be written, a full disk
            where = f"{e.filename}: " if e.filename else ""
            _fail(f"{where}{e.strerror or e}")

    return wrapper


@contextlib.contextmanager
def _compile_notice(quiet: bool):
    """One line on stderr when numba first compiles a kernel in the block: a first run,
    whose cache is empty (or stale after an upgrade). Nothing on a warm run."""
    if quiet:
        yield
        return
    from numba.core import event

    class Notice(event.Listener):
        said = False

        def on_start(self, ev):  # under numba's compiler lock: one thread at a time
            if not self.said:
                self.said = True
                err.print("compiling kernels, first run only ...")

        def on_end(self, ev):
            pass

    with event.install_listener("numba:compile", Notice()):
        yield


def _set_threads(threads: int | None) -> None:
    if threads is not None:
        import numba

        most = numba.config.NUMBA_NUM_THREADS
        if not 1 <= threads <= most:
            raise UsageError(f"--threads: {threads} is outside 1..{most} (the CPUs this "
                             "process may use, or NUMBA_NUM_THREADS)")
        numba.set_num_threads(threads)


def _check_out(path: Path, force: bool, option: str = "--out") -> None:
    """An output file can be written: not a folder, not there (or ``force``), in a folder."""
    _refuse_existing([path], force, option)
    if not path.parent.is_dir():
        raise UsageError(f"{option}: folder {path.parent} does not exist")


def _refuse_existing(paths, force: bool, option: str = "--out") -> None:
    """None of the files ``paths`` is a folder, or exists unless ``force``."""
    for path in paths:
        if path.is_dir():
            raise UsageError(f"{option}: {path} is a folder; name a file to write")
        if path.exists() and not force:
            raise UsageError(f"{option}: {path} exists; pass --force to replace it")


def _check_folder(path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out: {path} exists and is not a folder")
    if not path.exists() and not path.parent.is_dir():
        raise UsageError(f"--out: folder {path.parent} does not exist")


def _load(path: str) -> Scenario:
    scenario = load_scenario(path)
    for w in scenario.warnings():
        _warn(w)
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
        message = str(e)
        for field, flag in _FLAGS.items():
            message = message.replace(f"options: planner.{field}", flag)
        raise UsageError(message) from None


#: planner fields and the options that set them
_FLAGS = {"time_limit_s": "--time-limit", "seed": "--seed", "algorithm": "--algorithm"}


def _fmt(x, spec=".1f") -> str:
    return "-" if x is None else format(x, spec)


def _plain(*cells) -> list[Text]:
    """Table cells shown as written, whatever the console's markup setting."""
    return [Text(str(c)) for c in cells]


def print_plan(plan, console: Console = out) -> None:
    """A short table of a team plan (its warnings are printed by :func:`_print_warnings`)."""
    table = Table(title=Text(f"{plan.scenario} — {plan.planner}, seed {plan.seed}"))
    for col in ("UAV", "status", "length km", "flown km", "cost", "speed m/s", "arrival s",
                "turn r km"):
        table.add_column(col, justify="left" if col in ("UAV", "status") else "right")
    for u in plan.uavs:
        c = u.chosen
        table.add_row(*_plain(
            u.id, u.status, _fmt(c.length_km if c else None, ".2f"),
            _fmt(u.trajectory.length_km if u.trajectory else None, ".2f"),
            _fmt(c.cost if c else None, ".3f"), _fmt(u.speed_mps), _fmt(u.arrival_s),
            _fmt(u.trajectory.min_radius_km if u.trajectory else None, ".2f"),
        ))
    console.print(table)
    console.print(
        f"team ETA: {_fmt(plan.eta_s)} s   status: {plan.status}   shared nodes: "
        f"{plan.shared_nodes}   crossings: {plan.crossings}   min separation: "
        f"{_fmt(plan.min_separation_km, '.2f')} km   plan time: {plan.plan_s * 1000:.0f} ms"
    )
    for a, b, k in plan.conflict_pairs:
        console.print(f"conflict: {a} and {b} share {k} node(s)", markup=False, emoji=False)
    if plan.eta_s is None and plan.status == "no_simultaneous_arrival":
        for u in plan.uavs:
            w = ", ".join(f"[{a:.1f}, {b:.1f}]" for a, b in u.windows_s)
            console.print(f"{u.id} can arrive in {w} s", markup=False, emoji=False)


def _print_warnings(data: dict) -> None:
    """Every warning of a result or a mission file's plans, one ``warning:`` line each."""
    from .outputs import is_mission, mission_warnings, plan_warnings

    lines = ([text for _, text in mission_warnings(data)] if is_mission(data)
             else plan_warnings(data))
    for text in lines:
        _warn(text)


Algorithm = Annotated[
    str | None,
    typer.Option("--algorithm", "-a",
                 help=f"{', '.join(PLANNER_NAMES[:-1])} or {PLANNER_NAMES[-1]}."),
]
Seed = Annotated[int | None, typer.Option("--seed", help="Random seed (default: the scenario's).")]
Threads = Annotated[int | None, typer.Option(
    "--threads", help="numba threads (default: as many as CPUs this process may use).")]
Force = Annotated[bool, typer.Option("--force", help="Replace existing output files.")]
TimeLimit = Annotated[
    float | None, typer.Option("--time-limit", help="Planning deadline in seconds.")
]
Quiet = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing, no progress bar.")]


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
    quiet: Quiet = False,
) -> None:
    """Plan the team once (pre-planning) and write result.json.

    result.json holds, per UAV, the chosen path, its length, cost, speed and arrival, the
    candidates and the smoothed trajectory; the team's ETA, status, conflicts and notes;
    and the scenario (see docs/model.md). Each note is also printed as a warning.
    """
    from ._warm import warm_up
    from .planning import plan_team
    from .results import write_json

    sc = _with_planner(_load(scenario), seed=seed, algorithm=algorithm, time_limit_s=time_limit)
    _check_out(out_path, force)
    _set_threads(threads)
    warm_up(sc, helper=True)  # a first run compiles in two processes
    result = plan_team(sc)
    data = result.to_dict()
    write_json(out_path, data)
    if not quiet:
        print_plan(result, out)
        _print_warnings(data)
        out.print(f"wrote {out_path}")


@app.command()
@_guard
def schema() -> None:
    """Print the JSON Schema of scenario files."""
    print(json.dumps(Scenario.model_json_schema(), indent=2))


def print_mission(mission, console: Console = out,
                  warnings: list[tuple[int | None, str]] = ()) -> None:
    """The mission timeline and its summary numbers.

    ``warnings`` are ``(event index, text)`` pairs (:func:`uavplan.outputs.mission_warnings`):
    each is a ``warning`` row after its event (before all events for ``None``).
    """
    table = Table(title=Text(f"mission {mission.scenario.name} — seed {mission.seed}"))
    for col in ("t s", "event", "UAV", "threat", "ETA s", "compute ms", "detail"):
        table.add_column(col, justify="right" if col in ("t s", "ETA s", "compute ms") else "left")

    def warning_rows(index: int | None, t_s: float) -> None:
        for _, text in (w for w in warnings if w[0] == index):
            table.add_row(*_plain(f"{t_s:.2f}", "warning", "", "", "", "", text))

    warning_rows(None, 0.0)
    for k, e in enumerate(mission.events):
        table.add_row(*_plain(
            f"{e.t_s:.2f}", e.kind, e.uav or "", "" if e.threat is None else str(e.threat),
            _fmt(e.eta_s), _fmt(None if e.compute_s is None else e.compute_s * 1000),
            e.detail,
        ))
        warning_rows(k, e.t_s)
    console.print(table)
    for u in mission.uavs:
        console.print(
            f"{u.id}: {u.status} at {_fmt(u.arrival_s, '.2f')} s, threat flown "
            f"{u.threat_flown:.3f}, smallest turn radius {_fmt(u.min_turn_radius_km, '.2f')} km",
            markup=False, emoji=False,
        )
    console.print(
        f"replans: {mission.replans}   arrival spread: {_fmt(mission.arrival_spread_s, '.3f')} s"
        f"   closest approach: {_fmt(mission.min_separation_km, '.2f')} km   status: "
        f"{mission.status}   simulated in {mission.simulate_s:.2f} s"
    )


def _run_mission(sc: Scenario, out_dir: Path, quiet: bool) -> dict:
    """Fly the mission, write ``out_dir/mission.json``, print it; return the file's data."""
    from ._warm import warm_up
    from .mission import simulate
    from .outputs import mission_warnings
    from .results import write_json

    warm_up(sc, helper=True)  # a first run compiles in two processes
    with _progress_bar("flying the mission", quiet) as step:
        eta = [None]

        def progress(t_s, eta_s):
            eta[0] = eta_s or eta[0]
            if step and eta[0]:
                step(min(t_s, eta[0]), eta[0])

        mission = simulate(sc, progress=progress)
    data = mission.to_dict()
    write_json(out_dir / "mission.json", data)
    if not quiet:
        print_mission(mission, out, warnings=mission_warnings(data))
        _print_warnings(data)
        out.print(f"wrote {out_dir / 'mission.json'}")
    return data


@app.command()
@_guard
def simulate(
    scenario: Annotated[str, typer.Argument(help="Scenario file (YAML or JSON).")],
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Folder for mission.json.")] = Path(
        "mission"
    ),
    seed: Seed = None,
    algorithm: Algorithm = None,
    time_limit: TimeLimit = None,
    threads: Threads = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Fly the mission and write DIR/mission.json.

    The team is pre-planned, senses pop-up threats in flight, replans and arrives.
    mission.json holds every plan (the pre-plan, then one per replanning, each with its
    notes), the event timeline and each UAV's flown track (see docs/model.md). The notes
    are also printed as warnings, and shown in the timeline at their replan.
    """
    sc = _with_planner(_load(scenario), seed=seed, algorithm=algorithm, time_limit_s=time_limit)
    _check_folder(out_dir)
    _refuse_existing([out_dir / "mission.json"], force)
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
    """Fly the paper's mission; write its mission.json and report.

    The paper's three UAVs: the pre-plan, two pop-up threats met in flight, coordinated
    replanning and the simultaneous arrival, with no arguments. The folder's mission.json
    and report.html are replaced.
    """
    from .report import write_report
    from .scenario import builtin_scenario

    sc = builtin_scenario("paper_three_uav")
    report = out_dir / "report.html"
    _check_folder(out_dir)
    _refuse_existing([out_dir / "mission.json", report], force=True)  # folders only
    out_dir.mkdir(exist_ok=True)
    data = _run_mission(sc, out_dir, quiet=False)
    with _progress_bar("writing the report", False) as step:
        write_report(json.loads(json.dumps(data)), report, progress=step)
    out.print(f"wrote {report}  (open it in a browser)")


Frames = Annotated[int | None, typer.Option("--frames", help="Animation frames (default 120).")]
Fps = Annotated[int | None, typer.Option("--fps", help="Animation frames per second (default 12).")]


@contextlib.contextmanager
def _progress_bar(label: str, quiet: bool):
    """Yield ``update(done, total)`` driving a rich bar on a terminal, else ``None``."""
    if quiet or not err.is_terminal:
        yield None
        return
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    with Progress("{task.description}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=err, transient=True) as bar:
        task = bar.add_task(label, total=None)
        yield lambda done, total: bar.update(task, completed=done, total=total)


def _read_output(path: str) -> dict:
    from .outputs import load_output

    return load_output(path)


def _write_files(files: dict, force: bool) -> None:
    """Write ``{path: text or bytes}`` atomically, after checking that none would be replaced."""
    from .results import write_atomic

    _refuse_existing(files, force)
    for path, content in files.items():
        path.parent.mkdir(exist_ok=True)
        write_atomic(path, content)


def _animation_options(frames: int | None, fps: int | None) -> None:
    if frames is not None and not 2 <= frames <= 2000:
        raise UsageError(f"--frames: {frames} is outside 2..2000")
    if fps is not None and not 1 <= fps <= 60:
        raise UsageError(f"--fps: {fps} is outside 1..60")


InputFile = Annotated[str, typer.Argument(metavar="RESULT_OR_MISSION",
                                          help="result.json (plan) or mission.json (simulate).")]


@app.command()
@_guard
def plot(
    input_path: InputFile,
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Folder for the figures.")] = Path(
        "figures"
    ),
    svg: Annotated[bool, typer.Option("--svg", help="Write SVG files too.")] = False,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Draw the paper's figures of a result or mission (PNG, SVG)."""
    from . import plotting

    data = _read_output(input_path)
    _check_folder(out_dir)
    formats = ("png", "svg") if svg else ("png",)
    figs = plotting.figures(data)
    names = [out_dir / f"{name}.{fmt}" for name in figs for fmt in formats]
    _refuse_existing(names, force)
    files = {}
    with _progress_bar("drawing figures", quiet) as step:
        for k, path in enumerate(names):
            files[path] = plotting.render(figs[path.stem], path.suffix[1:])
            if step:
                step(k + 1, len(names))
    _write_files(files, force)
    if not quiet:
        out.print(f"wrote {len(files)} files to {out_dir}: "
                  f"{', '.join(p.name for p in files)}")


@app.command()
@_guard
def animate(
    mission_path: Annotated[str, typer.Argument(metavar="MISSION", help="mission.json.")],
    out_path: Annotated[Path, typer.Option("--out", "-o", help=".gif (or .mp4 with ffmpeg).")] = (
        Path("mission.gif")
    ),
    frames: Frames = None,
    fps: Fps = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Replay a mission as an animated GIF (or MP4 with ffmpeg)."""
    from . import plotting
    from .outputs import is_mission

    data = _read_output(mission_path)
    if not is_mission(data):
        raise ScenarioError(f"{mission_path}: a plan result, not a mission; animate needs the "
                            "mission.json of `uavplan simulate`")
    suffix = out_path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise UsageError(f"--out: {out_path.name} must end in .gif or .mp4")
    if suffix == ".mp4" and not plotting.can_write_mp4():
        raise UsageError("--out: writing .mp4 needs ffmpeg, which is not installed; "
                         "write a .gif instead")
    _animation_options(frames, fps)
    _check_out(out_path, force)
    with _progress_bar("animating", quiet) as step:
        plotting.animate(data, out_path, frames=frames, fps=fps, progress=step)
    if not quiet:
        out.print(f"wrote {out_path}")


@app.command()
@_guard
def report(
    input_path: InputFile,
    out_path: Annotated[Path, typer.Option("--out", "-o", help="HTML file to write.")] = Path(
        "report.html"
    ),
    animation: Annotated[bool, typer.Option(help="Embed the mission replay.")] = True,
    frames: Frames = None,
    fps: Fps = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Write a self-contained HTML report of a result or a mission.

    Warnings first, then the scenario, per-UAV numbers, the figures, the animation and the
    event timeline, all in one file.
    """
    from .report import write_report

    data = _read_output(input_path)
    _animation_options(frames, fps)
    _check_out(out_path, force)
    with _progress_bar("writing report", quiet) as step:
        write_report(data, out_path, animation=animation, frames=frames, fps=fps,
                     progress=step)
    if not quiet:
        out.print(f"wrote {out_path}")


ExportPlan = Annotated[str | None, typer.Option(
    "--plan", help="flown (default): the whole route flown, launch point to target; final: "
    "the last plan from where it starts, for upload in flight after a replan; pre: the "
    "pre-plan (final and pre: missions only).")]
HeightM = Annotated[float | None, typer.Option(
    "--height-m", help="Flight height above home (the launch point), m (default 100).")]
Dem = Annotated[Path | None, typer.Option(
    "--dem", help="GeoTIFF DEM: waypoints are raised to keep --clearance-m above its ground "
    "(needs uavplan\\[terrain]).")]
ClearanceM = Annotated[float | None, typer.Option(
    "--clearance-m", help="Clearance above the DEM's ground, m (default: --height-m).")]


@app.command()
@_guard
def export(
    input_path: InputFile,
    fmt: Annotated[str, typer.Option("--format", "-f",
                                     help="geojson, csv, kml, wpl or qgc-plan.")],
    out_path: Annotated[Path, typer.Option(
        "--out", "-o",
        help="File (geojson, csv, kml) or folder of one file per UAV (wpl, qgc-plan)."
    )],
    plan: ExportPlan = None,
    height_m: HeightM = None,
    dem: Dem = None,
    clearance_m: ClearanceM = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Export each UAV's route: GeoJSON, CSV, KML or MAVLink missions.

    MAVLink missions are QGC WPL 110 files (wpl) or QGroundControl .plan files (qgc-plan).
    """
    from .export import FOLDER_FORMATS, FORMATS, PLANS, Heights, export_files
    from .outputs import is_mission
    from .terrain import Terrain

    if fmt not in FORMATS:
        raise UsageError(f"--format: {fmt!r} is not one of {', '.join(FORMATS)}")
    if plan is not None and plan not in PLANS:
        raise UsageError(f"--plan: {plan!r} is not one of {', '.join(PLANS)}")
    if height_m is not None and not 0 < height_m <= 20_000:
        raise UsageError(f"--height-m: {height_m:g} is outside (0, 20000] m")
    if clearance_m is not None and not 0 <= clearance_m <= 20_000:
        raise UsageError(f"--clearance-m: {clearance_m:g} is outside [0, 20000] m")
    if clearance_m is not None and dem is None:
        raise UsageError("--clearance-m: a clearance above the ground needs --dem")
    given = [f for f, v in (("--height-m", height_m), ("--dem", dem)) if v is not None]
    if given and fmt in ("csv", "kml"):
        raise UsageError(f"{given[0]}: the {fmt} export has no heights "
                         "(heights go into wpl, qgc-plan and geojson)")
    data = _read_output(input_path)
    if plan in ("final", "pre") and not is_mission(data):
        raise UsageError(f"--plan {plan}: {input_path} is a plan result (one plan), not a "
                         "mission; --plan final and pre choose among a mission's plans")
    if fmt in FOLDER_FORMATS:
        _check_folder(out_path)
    else:
        _check_out(out_path, force)
    terrain = None
    if dem is not None:
        try:
            terrain = Terrain.open(dem)
        except ScenarioError as e:
            raise UsageError(f"--dem: {e}") from None
    heights = Heights(100.0 if height_m is None else height_m, terrain, clearance_m)
    try:
        files = export_files(data, fmt, out_path, plan=plan or "flown", heights=heights)
    except ScenarioError as e:
        if terrain is not None and str(dem) in str(e):
            raise UsageError(f"--dem: {e}") from None
        raise
    _write_files(files, force)
    if not quiet:
        out.print(f"wrote {', '.join(str(p) for p in files)}")


def _sweep_client(scheduler: str | None, workers: int):
    """A client of the cluster at ``scheduler`` (the caller's: never shut down), or of a new
    local cluster of worker processes, returned so that it is closed after the run."""
    import logging

    import dask
    from distributed import Client, LocalCluster

    from . import sweep as sw

    if scheduler is not None:
        try:
            return Client(scheduler, timeout="10s"), None
        except (OSError, TimeoutError, ValueError) as e:
            raise UsageError(f"--scheduler: cannot connect to {scheduler}: {e}") from None
    # the processes are the parallelism: one numba thread each
    with dask.config.set(sw.LOCAL_CLUSTER_CONFIG):
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR,
                               env={"NUMBA_NUM_THREADS": "1"})
    return Client(cluster), cluster


@contextlib.contextmanager
def _sweep_bar(total: int, done: int, quiet: bool):
    """Yield ``advance(row)`` driving a bar of done/total, failures and ETA on a terminal."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

    bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[failed]} failed"), TextColumn("ETA"),
                   TimeRemainingColumn(), console=err, disable=quiet or not err.is_terminal)
    with bar:
        task = bar.add_task("sweep", total=total, completed=done, failed=0)

        def advance(row: dict) -> None:
            failed = bar.tasks[0].fields["failed"] + (row["error"] is not None)
            bar.update(task, advance=1, failed=failed)

        yield advance


@app.command("sweep")
@_guard
def sweep_command(
    sweep_file: Annotated[str, typer.Argument(metavar="SWEEP", help="Sweep file (YAML/JSON).")],
    out_path: Annotated[Path, typer.Option(
        "--out", "-o", help="Results folder: one parquet part per finished item.")
    ] = Path("results.parquet"),
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", help="Address of a running Dask scheduler, tcp://host:port "
                            "(default: start a local cluster).")] = None,
    workers: Annotated[int | None, typer.Option(
        "--workers", "-w", help="Worker processes of the local cluster (default 2).")] = None,
    limit: Annotated[int | None, typer.Option(
        "--limit", help="Run only the first N items; a later run continues.")] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Start over in a folder that holds other results.")] = False,
    quiet: Quiet = False,
) -> None:
    """Run a sweep on Dask; the same command resumes it.

    Finished items are kept in the results folder, so a run that stops can be continued.
    """
    from . import sweep as sw

    spec = sw.load_sweep(sweep_file)
    if workers is not None and scheduler is not None:
        raise UsageError("--workers: the cluster at --scheduler has its own workers")
    if workers is not None and not 1 <= workers <= 256:
        raise UsageError(f"--workers: {workers} is outside 1..256")
    if limit is not None and limit < 1:
        raise UsageError(f"--limit: {limit} is below 1")
    try:
        store = sw.results_store(out_path, spec, force=force)
    except ScenarioError as e:
        raise UsageError(f"--out: {e}") from None
    total = min(limit or len(spec.items()), len(spec.items()))
    todo = sw.pending_items(spec, store, limit)
    if not todo:
        if not quiet:
            out.print(f"nothing to run: all {total} items are in {out_path}")
        return
    client, cluster = _sweep_client(scheduler, workers or 2)
    failed = 0
    try:
        with _sweep_bar(total, total - len(todo), quiet) as advance:
            for row in sw.run_items(client, spec, todo, store):
                failed += row["error"] is not None
                advance(row)
    except sw.ClusterError as e:
        _fail(str(e), status=1)
    except KeyboardInterrupt:
        err.print(f"interrupted: finished items are in {out_path}; run the same command to "
                  "continue", soft_wrap=True)
        raise typer.Exit(130) from None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    if not quiet:
        out.print(f"ran {len(todo)} items ({failed} failed), {total - len(todo)} were done "
                  f"before; results in {out_path}", soft_wrap=True)


@app.command("sweep-report")
@_guard
def sweep_report(
    results: Annotated[Path, typer.Argument(metavar="RESULTS",
                                            help="Results folder written by uavplan sweep.")],
    out_dir: Annotated[Path, typer.Option(
        "--out", "-o", help="Folder for summary.csv, summary.md and by_<parameter>.png.")
    ] = Path("sweep-report"),
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Summarize a sweep per parameter setting, with plots.

    summary.csv and summary.md, and the summary against each swept parameter.
    """
    from . import sweep as sw
    from .plotting import marginal_png

    res = sw.read_results(results)
    _check_folder(out_dir)
    rows = sw.summarize(res)
    title = f"{res.name}: {res.table.num_rows} of {res.items} items"
    markdown = sw.summary_markdown(rows, title)
    files = {out_dir / "summary.csv": sw.summary_csv(rows), out_dir / "summary.md": markdown}
    for p in res.params:
        by_value = sw.summarize(res, by=[p])
        if len(by_value) > 1:
            files[out_dir / f"by_{p}.png"] = marginal_png(p, by_value, res.name)
    _write_files(files, force)
    if not quiet:
        out.print(markdown, markup=False, soft_wrap=True, end="")
        out.print(f"wrote {', '.join(str(p) for p in files)}", soft_wrap=True)


def print_bench(result, console: Console = out) -> None:
    """The benchmark's table, its notes, then every target as met or NOT met."""
    table = Table(title="uavplan bench (cost ratio: team Eq. 3 cost / exact lower bound)")
    cols = ("suite", "planner", "runs", "plan s med", "plan s max", "cost ratio med",
            "cost ratio worst", "closest km", "pairs < sep (runs)", "threat km",
            "shared nodes (runs)", "crossings", "ETA found", "ETA s med", "turn viol.",
            "peak RSS MiB")
    for col in cols:
        text = col in ("suite", "planner")
        table.add_column(col, justify="left" if text else "right", no_wrap=text)
    for r in result.rows:
        table.add_row(
            r["suite"], r["planner"], str(r["runs"]), _fmt(r["plan_s_median"], ".3f"),
            _fmt(r["plan_s_max"], ".3f"), _fmt(r["cost_ratio_median"], ".4f"),
            _fmt(r["cost_ratio_worst"], ".4f"), _fmt(r["min_separation_km"], ".3f"),
            f"{r['pairs_below']} ({r['runs_with_pairs']})", f"{r['threat_km']:.2f}",
            f"{r['shared_nodes']} ({r['runs_with_shared_nodes']})", str(r["crossings"]),
            f"{r['eta_found']}/{r['runs']}", _fmt(r["eta_s"]), str(r["turn_violations"]),
            _fmt(r["peak_rss_mb"], ".0f"),
        )
    # wide enough for every column, on a narrow terminal too (a pipe counts as 80 wide)
    wide = Console(file=console.file, width=max(console.width, 210), highlight=False,
                   markup=False, emoji=False, force_terminal=console.is_terminal,
                   color_system=console.color_system)
    wide.print(table)
    # the notes name things like pip install 'uavplan[bench]': never read as markup
    for note in result.notes:
        console.print(f"note: {note}", soft_wrap=True, markup=False, emoji=False)
    for t in result.targets:
        verdict = "measured" if t.met is None else ("met" if t.met else "NOT met")
        console.print(f"{verdict}: {t.text}", soft_wrap=True, markup=False, emoji=False)


@app.command("bench")
@_guard
def bench_command(
    suite: Annotated[list[str] | None, typer.Option(
        "--suite", "-s", help="paper, random, crowded, large or threads; repeat for several "
                              "(default: all, large without its 100-UAV case).")] = None,
    json_path: Annotated[Path | None, typer.Option(
        "--json", help="Write the rows as a JSON list.")] = None,
    seeds: Annotated[int | None, typer.Option(
        "--seeds", help="Runs per suite (default: paper 10, random 30, crowded 10, large 1, "
                        "threads 5).")] = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Benchmark the planners on the same scenarios and seeds.

    One row per suite and planner.
    """
    from . import bench as bm
    from .results import dumps, json_ready, write_atomic

    for name in suite or ():
        if name not in bm.SUITES:
            raise UsageError(f"--suite: {name!r} is not one of {', '.join(bm.SUITES)}")
    if seeds is not None and not 1 <= seeds <= 1000:
        raise UsageError(f"--seeds: {seeds} is outside 1..1000")
    if json_path is not None:
        _check_out(json_path, force, "--json")
    with _progress_bar("benchmarking", quiet) as step:
        result = bm.run_bench(list(dict.fromkeys(suite)) if suite else None, seeds,
                              progress=step)
    if json_path is not None:
        write_atomic(json_path, dumps(json_ready(result.rows)))
    if not quiet:
        print_bench(result)
        if json_path is not None:
            out.print(f"wrote {json_path}")


@app.command("import-geojson")
@_guard
def import_geojson(
    geojson_path: Annotated[Path, typer.Argument(
        metavar="GEOJSON", help="A GeoJSON FeatureCollection ([lon, lat] coordinates).")],
    out_path: Annotated[Path, typer.Option("--out", "-o", help="Scenario YAML to write.")] = (
        Path("scenario.yaml")),
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Build a scenario file from a GeoJSON FeatureCollection.

    The role property of each feature says what it is:

    \b
      role: start, uav: ID    Point; optional speed_mps: [min, max] (default
                              200-300) and min_turn_radius_km
      role: target, uav: ID   Point; one start and one target per UAV
      role: threat            Point with radius_km, or Polygon (its enclosing
                              circle); optional grade (default 1); popup: true
                              with appears_at_s (default 0) for a pop-up threat

    The collection's own properties may give name, description, origin
    (lat_deg, lon_deg, alt_m) and region (width_km, height_km, spacing_km).
    Without an origin it is the south-west corner of the features' bounding box
    less a margin (5% of their extent, at least 2 km); the region covers every
    feature with that margin. The file written gives points as [lat_deg, lon_deg]
    (start_latlon, target_latlon, center_latlon) and loads with uavplan plan.
    """
    from .geojson_import import scenario_from_geojson, scenario_yaml
    from .results import write_atomic
    from .scenario import parse_scenario, read_tree

    tree = scenario_from_geojson(read_tree(geojson_path), str(geojson_path),
                                 name=geojson_path.stem)
    _check_out(out_path, force)
    write_atomic(out_path, scenario_yaml(tree))
    if not quiet:
        sc = parse_scenario(tree, str(out_path))
        for w in sc.warnings():
            _warn(w)
        o = sc.origin
        out.print(f"wrote {out_path}: UAVs {len(sc.uavs)}, threats {len(sc.threats)} known "
                  f"and {len(sc.popup_threats)} pop-up; region {sc.region.width_km:g} x "
                  f"{sc.region.height_km:g} km from origin {o.lat_deg:.6f}, {o.lon_deg:.6f}",
                  soft_wrap=True)


@app.command("scenarios")
def list_scenarios() -> None:
    """List the built-in scenarios (usable by name)."""
    for name in BUILTIN_SCENARIOS:
        print(name)


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
