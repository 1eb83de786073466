"""Max-Min adaptive ant colony optimisation (model §3)."""

from .colony import AntColonies, ColonyResult

__all__ = ["AntColonies", "ColonyResult"]
