"""Compile (or load from numba's cache) the kernels a mission needs, before its clock starts.

The kernels fall into two groups of about equal compile time (about 18 s each on an
empty cache, ``benchmarks/bench_coldstart.py``):

- **searches**: the space-time repair's timing and timed search
  (:func:`uavplan.repair.warm_up`), the exact searches (:func:`uavplan.exact.warm_up`)
  and the colonies (a small query with the scenario's own planner settings);
- **team**: the candidates (shortcuts, smoother, turn check), the decider and the
  separation check, by planning two of the scenario's UAVs that cross at the same
  instant on straight paths.

numba compiles one kernel at a time in a process. On a first run (numba's cache lacks the
searches' main kernels) with at least two usable CPUs, ``warm_up(scenario, helper=True)``
starts ``python -m uavplan._warm``, which compiles the searches into the cache while
this process compiles the team's; this process then loads the searches' kernels from
the cache. A helper that fails or dies only leaves its kernels to be compiled here. A
warm cache starts no helper.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from ._runtime import usable_cpus
from .scenario import Planner as PlannerSettings
from .scenario import Scenario

__all__ = ["first_run", "warm_up"]

#: The command that compiles the searches' group into the cache; the scenario's planner
#: settings (JSON) follow as its argument.
HELPER = (sys.executable, "-m", "uavplan._warm")
#: The planners whose searches are the colonies'.
COLONY_PLANNERS = ("aco", "ant-system")


def _cached(kernel) -> bool:
    """Whether numba's cache holds compiled code of ``kernel`` (its index file exists)."""
    try:
        index = kernel._cache._cache_file._index_path
    except AttributeError:  # a numba with another cache layout: assume it does
        return True
    return os.path.exists(index)


def first_run(settings: PlannerSettings) -> bool:
    """Whether the searches' group is still to be compiled (numba's cache lacks one of its
    main kernels: a fresh install, a new cache folder)."""
    from . import _spacetime
    from .aco import _kernels

    kernels = [_spacetime.timed_astar, _spacetime.schedule]
    if settings.algorithm in COLONY_PLANNERS:
        kernels.append(_kernels._lane)
    return not all(_cached(k) for k in kernels)


def searches(p: PlannerSettings) -> None:
    """The timing's, the timed search's and the exact searches' kernels, and the colonies'
    (if the planner settings ``p`` name a colony planner)."""
    from . import exact, repair
    from .mesh import Mesh, turn_steps
    from .planners import Query, make_planner

    repair.warm_up()  # the timing's kernels first: the team's group needs them soonest
    exact.warm_up()
    if p.algorithm in COLONY_PLANNERS:
        mesh = Mesh(4.0, 4.0, 1.0)
        query = Query(mesh=mesh, ids=("a", "b"), starts=np.array([0, 4], dtype=np.int64),
                      headings=np.array([-1, -1], dtype=np.int64),
                      targets=np.array([24, 20], dtype=np.int64),
                      turn=turn_steps(p.max_turn_deg))
        make_planner(p.algorithm, p).plan(query, np.random.default_rng(0))


class _Straight:
    """A planner of one straight path per UAV along a mesh row or column."""

    name = "straight"
    repairs = True

    def plan(self, query, rng, stop=None):
        from .planners import PlannerResult
        from .statuses import PlannerStatus

        paths = []
        for s, t in zip(query.starts, query.targets, strict=True):
            sy, sx = divmod(int(s), query.mesh.nx)
            ty, tx = divmod(int(t), query.mesh.nx)
            n = max(abs(tx - sx), abs(ty - sy))
            xs = np.rint(np.linspace(sx, tx, n + 1)).astype(np.int64)
            ys = np.rint(np.linspace(sy, ty, n + 1)).astype(np.int64)
            paths.append(((ys * query.mesh.nx + xs).astype(np.int64),))
        return PlannerResult(PlannerStatus.APPROXIMATE, tuple(paths),
                             tuple((1.0,) for _ in paths), (0,) * len(paths))

    def clear(self) -> None:
        """Nothing is learned."""


def team(scenario: Scenario) -> None:
    """The candidates', decider's and separation check's kernels (two of the scenario's
    UAVs cross the middle of its region at the same instant)."""
    from . import separation, smoothing
    from .planning import plan_team

    r = scenario.region
    w, h = r.width_km, r.height_km
    u = scenario.uavs[0]
    crossing = [u.model_copy(update={"id": "warm-1", "start_km": (0.25 * w, 0.5 * h),
                                     "target_km": (0.75 * w, 0.5 * h)}),
                u.model_copy(update={"id": "warm-2", "start_km": (0.5 * w, 0.25 * h),
                                     "target_km": (0.5 * w, 0.75 * h)})]
    plan = plan_team(scenario.model_copy(update={"uavs": crossing, "popup_threats": []}),
                     planner=_Straight())
    separation.closest_approach(plan.uavs[0].motion, plan.uavs[1].motion, 1.0)
    # the scalar kernels the turn check calls from Python (at arcs near threats)
    smoothing._point_segment_km(*(0.5,) * 6)
    smoothing._arc_gap_km(*(0.5,) * 8)
    smoothing._cuts_threat(*(0.5,) * 13)


def warm_up(scenario: Scenario, algorithm: str | None = None, helper: bool = False) -> None:
    """Compile (or load) the kernels a mission of ``scenario`` needs (planned with
    ``algorithm``, by default the scenario's); with ``helper``, on a first run with two
    CPUs or more, the searches' group in a helper process meanwhile."""
    settings = scenario.planner
    if algorithm is not None:
        settings = settings.model_copy(update={"algorithm": algorithm})
    proc = None
    if helper and usable_cpus() >= 2 and first_run(settings):
        try:
            proc = subprocess.Popen([*HELPER, settings.model_dump_json()],
                                    stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)
        except OSError:
            pass
    try:
        team(scenario)
        if proc is not None:
            proc.wait()
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
            proc.wait()
    searches(settings)


def main() -> None:
    searches(PlannerSettings.model_validate_json(sys.argv[1]))


if __name__ == "__main__":
    main()
