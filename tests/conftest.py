"""Shared fixtures: the paper's scenario and mesh, and small hand-made scenarios."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from uavplan import _search as S
from uavplan.mesh import Mesh
from uavplan.scenario import builtin_scenario, parse_scenario

REPO = Path(__file__).resolve().parents[1]


def paper_scenario_file() -> Path:
    """``scenarios/paper_three_uav.yaml`` of the repository, else the packaged copy."""
    path = REPO / "scenarios" / "paper_three_uav.yaml"
    if path.exists():
        return path
    return Path(str(resources.files("uavplan") / "scenarios" / "paper_three_uav.yaml"))


def scenario_from(uavs, threats=(), width_km=12.0, height_km=12.0, spacing_km=1.0,
                  **planner):
    """A small validated scenario; ``uavs`` are ``(start_km, target_km)`` pairs."""
    return parse_scenario({
        "name": "hand-made",
        "region": {"width_km": width_km, "height_km": height_km, "spacing_km": spacing_km},
        "threats": [{"center_km": list(c), "radius_km": r, "grade": g} for c, r, g in threats],
        "uavs": [{"id": f"UAV-{k + 1}", "start_km": list(s), "target_km": list(t),
                  "speed_mps": [200, 300]} for k, (s, t) in enumerate(uavs)],
        "planner": planner,
    })


@pytest.fixture(scope="session")
def paper():
    return builtin_scenario("paper_three_uav")


@pytest.fixture(scope="session")
def paper_mesh(paper):
    """The paper's mesh; tests must not change it (plan_team only reads it)."""
    return Mesh.from_scenario(paper)


def with_planner(scenario, **changes):
    """The scenario with planner fields changed, validated again."""
    data = scenario.model_dump(mode="json")
    data["planner"].update(changes)
    return parse_scenario(data, scenario.name)


def cost_to_go_tables(mesh, targets, turn):
    """The cost-to-go heuristic's input for colonies flying to ``targets``.

    ``(ctg, slot)``: float32 ``ctg[slot[c]]`` is the exact turn-constrained cost-to-go
    towards colony ``c``'s target.
    """
    uniq, slot = np.unique(np.asarray(targets), return_inverse=True)
    blocked = np.zeros(mesh.n_nodes, dtype=np.bool_)
    ctg = np.stack([S.cost_to_go(mesh.neighbor, mesh.cost, int(t), turn, blocked)
                    for t in uniq]).astype(np.float32)
    return ctg, slot.astype(np.int64)


# -- result and mission files (see samples.py) --------------------------------------------


@pytest.fixture
def result_data():
    from samples import real_result

    return real_result()


@pytest.fixture
def mission_data():
    from samples import real_mission

    return real_mission()


@pytest.fixture
def hand_mission_data():
    from samples import hand_made_mission

    return hand_made_mission()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from samples import write_inputs

    return write_inputs(tmp_path_factory.mktemp("inputs"))
