"""Costing a path (model §2): Eq. 3 and the planners' keep-out term, one rule each.

The mesh's edge costs, a candidate's cost and the costs in result files all come from
these two functions, so the rule is written once.
"""

from __future__ import annotations

import numpy as np

__all__ = ["MARGIN_SHARE", "eq3", "keep_out_share"]

#: The keep-out term within the margin of a threat, as a share of the term inside one.
MARGIN_SHARE = 0.01


def eq3(threat, fuel, threat_weight: float):
    """Eq. 3: ``J = f * J_threat + (1 - f) * J_fuel``, with ``f = threat_weight``."""
    return threat_weight * threat + (1.0 - threat_weight) * fuel


def keep_out_share(inside, near) -> np.ndarray:
    """The share of ``cost.keep_out_per_km`` a piece of path pays per km: all of it
    where it passes inside a threat, :data:`MARGIN_SHARE` where it only comes within the
    smoother's corner cut of one (see :meth:`uavplan.mesh.Mesh.from_scenario`), else 0."""
    return np.where(inside, 1.0, np.where(near, MARGIN_SHARE, 0.0))
