"""Fuzzed result and mission files for plot, export and report.

Valid files with fields replaced by wrong types, out-of-range numbers or random trees,
or deleted. Each must be refused by uavplan's own one-line error (ScenarioError) or
be read and turned into exports, report rows and figures without any other exception.
"""

from __future__ import annotations

import copy
import json
import re

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from samples import real_mission, real_result
from test_fuzz_scenario import leaves, trees

from uavplan import export, plotting
from uavplan.outputs import check_output, uav_rows
from uavplan.scenario import ScenarioError


@pytest.fixture(scope="module")
def files():
    return {"result": real_result(), "mission": real_mission()}


def _paths(node, prefix=(), depth=0):
    yield prefix
    if depth > 6:
        return
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k), depth + 1)
    elif isinstance(node, list):
        for k, v in list(enumerate(node))[:3]:
            yield from _paths(v, (*prefix, k), depth + 1)


@st.composite
def mutation(draw, data):
    data = copy.deepcopy(data)
    paths = [p for p in _paths(data) if p]
    for _ in range(draw(st.integers(1, 2))):
        path = draw(st.sampled_from(paths))
        parent = data
        try:
            for key in path[:-1]:
                parent = parent[key]
            if draw(st.booleans()):
                parent[path[-1]] = draw(st.one_of(leaves, trees))
            else:
                del parent[path[-1]]
        except (KeyError, IndexError, TypeError):
            pass
    return data


def _use(data, figures: bool) -> None:
    try:
        check_output(data, "f.json")
    except ScenarioError as e:
        assert "\n" not in str(e) and str(e).startswith("f.json")
        return
    try:
        for fmt in ("geojson", "csv", "wpl", "qgc-plan"):
            export.export_files(data, fmt, "out")
        uav_rows(data)
        if figures:
            for fig in plotting.figures(data).values():
                plotting.render(fig)
    except ScenarioError as e:
        assert "\n" not in str(e)


CHEAP = settings(max_examples=400, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture,
                                        HealthCheck.too_slow])
DRAWN = settings(max_examples=8, deadline=None,
                 suppress_health_check=[HealthCheck.function_scoped_fixture,
                                        HealthCheck.too_slow])


@pytest.mark.parametrize("kind", ["result", "mission"])
@CHEAP
@given(data=st.data())
def test_fuzzed_files_are_exported_or_refused(files, kind, data):
    _use(data.draw(mutation(files[kind])), figures=False)


@pytest.mark.parametrize("kind", ["result", "mission"])
@DRAWN
@given(data=st.data())
def test_fuzzed_files_are_drawn_or_refused(files, kind, data):
    _use(data.draw(mutation(files[kind])), figures=True)


# -- examples hypothesis found, kept as regression cases ---------------------------------


def test_found_a_threat_far_outside_the_region_is_refused(files):
    """A threat centre moved 84 million km away made the figures' labels overflow."""
    data = json.loads(json.dumps(files["result"]))
    data["scenario_data"]["threats"][0]["center_km"][0] = -84195594
    with pytest.raises(ScenarioError, match=r"threats\[0\].center_km: .* does not reach"):
        check_output(data, "f.json")


def test_found_a_null_flown_length_falls_back_to_the_path_length(files):
    """``flown_length_km: null`` on a plan and its candidates (the file format allows it)
    made the ETA figure format None."""
    data = json.loads(json.dumps(files["mission"]))
    u = data["plans"][0]["uavs"][0]
    u["flown_length_km"] = None
    for cand in u["candidates"]:
        cand["flown_length_km"] = None
    check_output(data, "f.json")
    eta = plotting.figures(data)["eta"]
    labels = [t.get_text() for t in eta.axes[0].texts]
    assert f" {u['candidates'][0]['length_km']:.1f} km" in [x.split(" (")[0] for x in labels]


def test_found_a_flown_length_beyond_the_drawn_path_is_refused(files):
    """A flown_length_km of 1.5 million km asked the CSV export for billions of rows."""
    data = json.loads(json.dumps(files["result"]))
    data["uavs"][0]["flown_length_km"] = 1.5e6
    with pytest.raises(ScenarioError, match=r"uavs\[0\].flown_length_km: .* longer than"):
        check_output(data, "f.json")


def test_found_a_tiny_speed_is_refused_by_the_csv_export(files):
    """A speed_mps of 1e-300 asked the CSV export for an array too large to allocate."""
    data = json.loads(json.dumps(files["result"]))
    data["uavs"][0]["speed_mps"] = 1e-300
    uav = next(u for u in data["scenario_data"]["uavs"] if u["id"] == data["uavs"][0]["id"])
    uav["speed_mps"][0] = 1e-300  # in range, or check_output refuses it first
    check_output(data, "f.json")
    with pytest.raises(ScenarioError, match=r"speed_mps 1e-300 .* more than 10,000,000 CSV"):
        export.export_files(data, "csv", "out")
    export.export_files(data, "geojson", "out")  # the other formats have no time axis


@pytest.mark.parametrize("factor", [0.5, 2.0])
def test_a_planned_speed_outside_the_uavs_range_is_refused(files, factor):
    """A plan may only give a UAV a speed it can fly (model §5), in a result or a mission."""
    for kind, where in (("result", "uavs[0]"), ("mission", "plans[0].uavs[0]")):
        data = json.loads(json.dumps(files[kind]))
        plan = data["plans"][0] if kind == "mission" else data
        u = plan["uavs"][0]
        lo, hi = next(x["speed_mps"] for x in data["scenario_data"]["uavs"]
                      if x["id"] == u["id"])
        u["speed_mps"] = (lo if factor < 1 else hi) * factor
        with pytest.raises(ScenarioError, match=rf"{re.escape(where)}.speed_mps: .* outside the "
                                                rf"speed range .* of UAV '{u['id']}'"):
            check_output(data, "f.json")
        u["speed_mps"] = lo if factor < 1 else hi  # the bounds themselves are flyable
        check_output(data, "f.json")
