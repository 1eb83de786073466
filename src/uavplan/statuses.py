"""The status values of plans, planners, flights, missions and mission events.

They are ``StrEnum`` members: each compares equal to, and is written to files as, its
string value (``PlanStatus.OK == "ok"``).
"""

from __future__ import annotations

from enum import StrEnum

__all__ = ["PlanStatus", "PlannerStatus", "FlightStatus", "MissionStatus", "EventKind"]


class PlanStatus(StrEnum):
    """A team plan's status, and each UAV's in it.

    ``HOLD`` is a UAV's only (it flies holding loops to arrive with the others; the team
    is then ``OK``, with a note). ``TIMEOUT``: planning met its deadline and gives the best
    plan found so far. ``NO_SIMULTANEOUS_ARRIVAL``: no common arrival time exists (no ETA).
    ``INFEASIBLE``: some UAV has no path to its target. ``UNFLYABLE``: the team arrives
    together, but no set of candidates lets every UAV fly its turns (radius at least
    ``r(v)`` at its speed, no arc into a threat its corner avoids; only UAVs with a bank
    limit are judged); the UAVs whose trajectories cannot be flown have this status too.
    ``CONFLICT`` (a team's, with space-time deconfliction): some pair of UAVs comes closer
    than ``planner.separation_km`` at the same instant (``conflicts.violations`` says where
    and when); the plan is the closest to separated that was found in time.
    """

    OK = "ok"
    HOLD = "hold"
    TIMEOUT = "timeout"
    NO_SIMULTANEOUS_ARRIVAL = "no_simultaneous_arrival"
    INFEASIBLE = "infeasible"
    UNFLYABLE = "unflyable"
    CONFLICT = "conflict"


class PlannerStatus(StrEnum):
    """What the planner can say of its paths, as OMPL's planners do: ``EXACT`` (each UAV's
    path is optimal on its own), ``APPROXIMATE`` (good paths, optimality not proven) or
    ``TIMEOUT`` (stopped by its deadline)."""

    EXACT = "exact"
    APPROXIMATE = "approximate"
    TIMEOUT = "timeout"


class FlightStatus(StrEnum):
    """How a UAV's flight in a mission ended."""

    ARRIVED = "arrived"
    ABORTED = "aborted"


class MissionStatus(StrEnum):
    """A mission is ``OK`` when every UAV arrived, else ``ABORTED``."""

    OK = "ok"
    ABORTED = "aborted"


class EventKind(StrEnum):
    """The kinds of mission timeline events."""

    DETECT = "detect"
    UPDATE = "update"
    REPLAN = "replan"
    ARRIVE = "arrive"
    ABORT = "abort"
