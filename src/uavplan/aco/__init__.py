"""Max-Min adaptive ant colony optimisation (SPEC §3)."""

from .colony import AntColonies, ColonyResult

__all__ = ["AntColonies", "ColonyResult"]
