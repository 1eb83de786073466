"""The ``uavplan`` command line (typer). The only module that prints."""

from __future__ import annotations

import contextlib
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
        message = str(e)
        for field, flag in _FLAGS.items():
            message = message.replace(f"options: planner.{field}", flag)
        raise UsageError(message) from None


#: planner fields and the options that set them
_FLAGS = {"time_limit_s": "--time-limit", "seed": "--seed", "algorithm": "--algorithm"}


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
Threads = Annotated[int | None, typer.Option(
    "--threads", help="numba threads (default: as many as CPUs this process may use).")]
Force = Annotated[bool, typer.Option("--force", help="Replace an existing output file.")]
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

    with _progress_bar("flying the mission", quiet) as step:
        eta = [None]

        def progress(t_s, eta_s):
            eta[0] = eta_s or eta[0]
            if step and eta[0]:
                step(min(t_s, eta[0]), eta[0])

        mission = simulate(sc, progress=progress)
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
    time_limit: TimeLimit = None,
    threads: Threads = None,
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Fly the mission: pre-plan, sense pop-ups, replan, arrive; write DIR/mission.json."""
    sc = _with_planner(_load(scenario), seed=seed, algorithm=algorithm, time_limit_s=time_limit)
    if out_dir.exists() and not out_dir.is_dir():
        raise UsageError(f"--out: {out_dir} is not a folder")
    if not out_dir.parent.exists():
        raise UsageError(f"--out: folder {out_dir.parent} does not exist")
    if (out_dir / "mission.json").exists() and not force:
        raise UsageError(f"--out: {out_dir / 'mission.json'} exists; pass --force to replace it")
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
    """Fly the paper's three-UAV mission; write its mission.json and HTML report.

    The pre-plan, two pop-up threats met in flight, coordinated replanning and the
    simultaneous arrival, with no arguments.
    """
    from .report import write_report
    from .scenario import builtin_scenario

    sc = builtin_scenario("paper_three_uav")
    out_dir.mkdir(parents=True, exist_ok=True)
    mission = _run_mission(sc, out_dir, quiet=False)
    report = out_dir / "report.html"
    with _progress_bar("writing the report", False) as step:
        write_report(json.loads(json.dumps(mission.to_dict())), report, progress=step)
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


def _check_folder(path: Path) -> None:
    if path.exists() and not path.is_dir():
        raise UsageError(f"--out: {path} exists and is not a folder")
    if not path.exists() and not path.parent.exists():
        raise UsageError(f"--out: folder {path.parent} does not exist")


def _refuse_existing(paths, force: bool) -> None:
    for path in paths:
        if path.exists() and not force:
            raise UsageError(f"--out: {path} exists; pass --force to replace it")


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
    """Draw the paper's figures (PNG, and SVG with --svg) of a result or a mission."""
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
    """Replay a mission as an animated GIF (or MP4 where ffmpeg is installed)."""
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
    """Write one self-contained HTML report (figures, animation, timeline, per-UAV numbers)."""
    from .report import write_report

    data = _read_output(input_path)
    _animation_options(frames, fps)
    _check_out(out_path, force)
    with _progress_bar("writing report", quiet) as step:
        write_report(data, out_path, animation=animation, frames=frames, fps=fps,
                     progress=step)
    if not quiet:
        out.print(f"wrote {out_path}")


@app.command()
@_guard
def export(
    input_path: InputFile,
    fmt: Annotated[str, typer.Option("--format", "-f",
                                     help="geojson, csv, wpl or qgc-plan.")],
    out_path: Annotated[Path, typer.Option(
        "--out", "-o", help="File (geojson, csv) or folder of one file per UAV (wpl, qgc-plan)."
    )],
    force: Force = False,
    quiet: Quiet = False,
) -> None:
    """Export the final plans as GeoJSON, CSV or MAVLink missions (QGC WPL 110, .plan)."""
    from .export import FOLDER_FORMATS, FORMATS, export_files

    if fmt not in FORMATS:
        raise UsageError(f"--format: {fmt!r} is not one of {', '.join(FORMATS)}")
    data = _read_output(input_path)
    if fmt in FOLDER_FORMATS:
        _check_folder(out_path)
    else:
        _check_out(out_path, force)
    files = export_files(data, fmt, out_path)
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
    """Run a sweep on Dask; finished items are kept, so the same command resumes."""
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
        err.print(f"[bold red]error:[/] {e}", markup=True, soft_wrap=True)
        raise typer.Exit(1) from None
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
    """Summarize a sweep per parameter setting; plot the summary against each parameter."""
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
            "cost ratio worst", "shared nodes (runs)", "crossings", "ETA found", "ETA s med",
            "turn viol.", "peak RSS MiB")
    for col in cols:
        text = col in ("suite", "planner")
        table.add_column(col, justify="left" if text else "right", no_wrap=text)
    for r in result.rows:
        table.add_row(
            r["suite"], r["planner"], str(r["runs"]), _fmt(r["plan_s_median"], ".3f"),
            _fmt(r["plan_s_max"], ".3f"), _fmt(r["cost_ratio_median"], ".4f"),
            _fmt(r["cost_ratio_worst"], ".4f"),
            f"{r['shared_nodes']} ({r['runs_with_shared_nodes']})", str(r["crossings"]),
            f"{r['eta_found']}/{r['runs']}", _fmt(r["eta_s"]), str(r["turn_violations"]),
            _fmt(r["peak_rss_mb"], ".0f"),
        )
    # wide enough for every column, on a narrow terminal too (a pipe counts as 80 wide)
    wide = Console(file=console.file, width=max(console.width, 180), highlight=False,
                   force_terminal=console.is_terminal, color_system=console.color_system)
    wide.print(table)
    for note in result.notes:
        console.print(f"note: {note}", soft_wrap=True)
    for t in result.targets:
        verdict = "measured" if t.met is None else ("met" if t.met else "NOT met")
        console.print(f"{verdict}: {t.text}", soft_wrap=True)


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
    """Benchmark the planners on the same scenarios and seeds: one row per (suite, planner)."""
    from . import bench as bm
    from .results import dumps, json_ready, write_atomic

    for name in suite or ():
        if name not in bm.SUITES:
            raise UsageError(f"--suite: {name!r} is not one of {', '.join(bm.SUITES)}")
    if seeds is not None and not 1 <= seeds <= 1000:
        raise UsageError(f"--seeds: {seeds} is outside 1..1000")
    if json_path is not None:
        if json_path.exists() and (json_path.is_dir() or not force):
            raise UsageError(f"--json: {json_path} exists; pass --force to replace it"
                             if not json_path.is_dir() else f"--json: {json_path} is a folder")
        if not json_path.parent.exists():
            raise UsageError(f"--json: folder {json_path.parent} does not exist")
    with _progress_bar("benchmarking", quiet) as step:
        result = bm.run_bench(list(dict.fromkeys(suite)) if suite else None, seeds,
                              progress=step)
    if json_path is not None:
        write_atomic(json_path, dumps(json_ready(result.rows)))
    if not quiet:
        print_bench(result)
        if json_path is not None:
            out.print(f"wrote {json_path}")


@app.command("scenarios")
def list_scenarios() -> None:
    """List the built-in scenarios (usable by name wherever a scenario file is asked)."""
    for name in BUILTIN_SCENARIOS:
        print(name)


def main() -> None:  # pragma: no cover - entry point
    app()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(app())
