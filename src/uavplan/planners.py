"""The planners behind one protocol, and the registry that names them.

A planner answers a :class:`Query` (the mesh, each UAV's departure node and heading, its
target, the turning rule) under a stop condition (:mod:`uavplan.stop`) with a
:class:`PlannerResult`: a status and each UAV's candidate paths. ``plan_team`` then costs
and smooths the candidates, lets the coordination decider choose, and repairs conflicts
when the planner asks for it. This is OMPL's split of the query, the planner and the
termination condition.

To add a planner: write a class with the :class:`Planner` attributes and methods, and add
one line to :data:`PLANNERS` naming its factory. The scenario's ``planner.algorithm``
choices, the command line's ``--algorithm`` and ``plan_team`` all take the names from
there.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

from .statuses import PlannerStatus

if TYPE_CHECKING:
    import numpy as np

    from .mesh import Mesh
    from .scenario import Planner as PlannerSettings
    from .stop import Stop

__all__ = ["Query", "PlannerResult", "Planner", "PLANNERS", "PLANNER_NAMES", "make_planner"]


@dataclass(frozen=True, eq=False)
class Query:
    """What to plan: UAV ``i`` (id ``ids[i]``) from node ``starts[i]``, reached with heading
    ``headings[i]`` (-1: free), to node ``targets[i]``; headings may change by at most
    ``turn`` 45-degree steps a move."""

    mesh: Mesh
    ids: tuple[str, ...]
    starts: np.ndarray
    headings: np.ndarray
    targets: np.ndarray
    turn: int


@dataclass(frozen=True, eq=False)
class PlannerResult:
    """A planner's answer: per UAV its candidate node paths (cheapest first; none when it
    found no path), its best cost per iteration, and its dead ants (ACO). ``bounds`` may
    give, per target node, a lower bound of each node's cost to it (what the planner
    computed anyway; the searches after it use it instead of computing it again)."""

    status: PlannerStatus
    paths: tuple[tuple[np.ndarray, ...], ...]
    convergence: tuple[tuple[float, ...], ...]
    dead_ants: tuple[int, ...]
    bounds: Mapping[int, np.ndarray] = field(default_factory=dict)


class Planner(Protocol):
    """A multi-UAV path planner.

    ``name`` labels its results; ``repairs`` says whether ``plan_team`` runs the conflict
    repair on its candidates (when ``planner.repair`` is on): planners that already keep
    the UAVs apart, or that ignore each other on purpose, say no. ``plan`` may be called
    again for a new query (replanning) and may use what it learned (the colonies'
    pheromone, OMPL's ``clear_query``); ``clear`` forgets it.
    """

    name: str
    repairs: bool

    def plan(self, query: Query, rng: np.random.Generator, stop: Stop) -> PlannerResult: ...

    def clear(self) -> None: ...


def _aco(settings: PlannerSettings) -> Planner:
    from .aco import AntColonies

    return AntColonies.from_planner(settings)


def _ant_system(settings: PlannerSettings) -> Planner:
    from .aco import AntColonies

    return AntColonies.from_planner(settings, max_min=False)


def _exact(settings: PlannerSettings) -> Planner:
    from .exact import ExactPlanner

    return ExactPlanner()


def _prioritized(settings: PlannerSettings) -> Planner:
    from .exact import PrioritizedPlanner

    return PrioritizedPlanner()


#: Planner names and the factories that make them from a scenario's ``planner`` block:
#: ``aco`` (Max-Min ACO, the default), ``exact`` (each UAV optimal alone), ``prioritized``
#: (UAVs planned optimally one after another) and ``ant-system`` (the classic Ant System).
PLANNERS: dict[str, Callable[[PlannerSettings], Planner]] = {
    "aco": _aco,
    "exact": _exact,
    "prioritized": _prioritized,
    "ant-system": _ant_system,
}
PLANNER_NAMES = tuple(PLANNERS)


def make_planner(name: str, settings: PlannerSettings) -> Planner:
    """The planner called ``name``, set up from the scenario's ``planner`` block."""
    try:
        factory = PLANNERS[name]
    except KeyError:
        raise ValueError(f"unknown planner {name!r}; one of {', '.join(PLANNER_NAMES)}") from None
    return factory(settings)
