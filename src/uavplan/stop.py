"""When a planner stops: composable stop conditions, in the manner of OMPL's
``PlannerTerminationCondition``.

A stop condition is a callable that answers "stop now?". The planners ask it between
pieces of work (the colonies between kernel calls, the exact planners between searches,
the conflict repair between reroutes), so a condition is checked often but never inside a
compiled kernel. Conditions compose with ``|`` (stop when any of them says so).
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

__all__ = ["Stop", "Never", "Deadline", "AnyOf", "Flag", "NEVER", "within"]


class Stop:
    """A stop condition: ``stop()`` is true once the planner should stop."""

    def __call__(self) -> bool:
        raise NotImplementedError

    def __or__(self, other: Stop) -> AnyOf:
        return AnyOf((self, other))


@dataclass(frozen=True)
class Never(Stop):
    """Never stop early: run the planner's own budget (iterations, searches) to its end."""

    def __call__(self) -> bool:
        return False


@dataclass(frozen=True)
class Deadline(Stop):
    """Stop once ``time.perf_counter()`` passes ``at_s``."""

    at_s: float

    @classmethod
    def after(cls, seconds: float) -> Deadline:
        """The deadline ``seconds`` from now."""
        return cls(time.perf_counter() + seconds)

    def __call__(self) -> bool:
        return time.perf_counter() > self.at_s


@dataclass(frozen=True)
class AnyOf(Stop):
    """Stop when any of ``parts`` says so."""

    parts: tuple[Stop, ...]

    def __call__(self) -> bool:
        return any(part() for part in self.parts)


class Flag(Stop):
    """Stop once :meth:`set` (by another thread, say: work that has become moot)."""

    def __init__(self) -> None:
        self._event = threading.Event()

    def set(self) -> None:
        self._event.set()

    def __call__(self) -> bool:
        return self._event.is_set()


NEVER = Never()


def within(seconds: float | None) -> Stop:
    """A :class:`Deadline` ``seconds`` from now, or :data:`NEVER` for ``None``."""
    return NEVER if seconds is None else Deadline.after(seconds)
