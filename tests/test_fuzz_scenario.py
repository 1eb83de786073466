"""Fuzzed scenario input: the only allowed failure is uavplan's own one-line error.

Hypothesis draws random YAML/JSON trees, and valid scenarios with one field replaced by
an out-of-range number, a wrong type, a huge or tiny value or a unicode string. Every
example must either validate or raise ScenarioError with one line per problem (at most
MAX_ERRORS, and one saying how many more), each naming the file; through the CLI, exit
status 2, one ``error:`` line each, no traceback and no output file.
"""

from __future__ import annotations

import json
import math

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from uavplan.cli import app
from uavplan.scenario import MAX_ERRORS, Scenario, ScenarioError, parse_scenario

VALID = {
    "name": "fuzz",
    "region": {"width_km": 8, "height_km": 8, "spacing_km": 1.0},
    "cost": {"threat_weight": 0.75},
    "threats": [{"center_km": [4, 4], "radius_km": 1.5, "grade": 2}],
    "popup_threats": [{"center_km": [2, 6], "radius_km": 1, "grade": 1, "appears_at_s": 3}],
    "threat_updates": [{"threat": 0, "at_s": 5, "radius_km": 2}],
    "uavs": [
        {"id": "UAV-1", "start_km": [1, 1], "target_km": [7, 7], "speed_mps": [200, 300]},
        {"id": "UAV-2", "start_km": [7, 1], "target_km": [1, 7], "speed_mps": [200, 300]},
    ],
    "planner": {"ants": 5, "iterations": 4, "seed": 3},
    "simulation": {"dt_s": 1.0, "sensor_range_km": 2},
}

leaves = st.one_of(
    st.none(), st.booleans(),
    st.integers(min_value=-(10**18), max_value=10**18),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, -1, 1e-300, 1e300, -0.0, 45, 46, 180, 360, 2**63, 0.5, 1.0]),
    st.text(max_size=16),
    st.sampled_from(["UAV-1", "ü✈ drone", "", " ", "aco", "paper", "exact"]),
)
trees = st.recursive(
    leaves,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner,
                                                               max_size=5),
    max_leaves=25,
)


def _paths(node, prefix=()):
    """Every key path into a JSON tree."""
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _paths(v, (*prefix, k))


PATHS = [p for p in _paths(VALID) if p]


@st.composite
def mutated(draw):
    data = json.loads(json.dumps(VALID))
    for _ in range(draw(st.integers(1, 3))):
        path = draw(st.sampled_from(PATHS))
        parent = data
        try:
            for key in path[:-1]:
                parent = parent[key]
            kind = draw(st.sampled_from(["replace", "replace", "delete", "extra"]))
            if kind == "replace":
                parent[path[-1]] = draw(trees)
            elif kind == "delete":
                del parent[path[-1]]
            elif isinstance(parent, dict):
                parent[draw(st.text(min_size=1, max_size=8))] = draw(leaves)
        except (KeyError, IndexError, TypeError):
            pass  # an earlier mutation removed the place
    return data


def _check(data) -> Scenario | None:
    try:
        return parse_scenario(data, "fuzz.yaml")
    except ScenarioError as e:
        lines = str(e).split("\n")
        assert 1 <= len(lines) <= MAX_ERRORS + 1
        assert len(set(lines)) == len(lines)  # no problem told twice
        for line in lines:
            assert line.startswith("fuzz.yaml: ") and 11 < len(line) < 400, line
        return None


@settings(max_examples=800, deadline=None)
@given(trees)
def test_random_trees_validate_or_fail_with_one_line(tree):
    _check(tree)


@settings(max_examples=1000, deadline=None)
@given(mutated())
def test_mutated_scenarios_validate_or_fail_with_one_line(data):
    sc = _check(data)
    if sc is not None:
        # a scenario that validates is usable: finite numbers, UAVs inside the region
        for u in sc.uavs:
            lo, hi = u.speed_mps
            assert 0 < lo <= hi and math.isfinite(hi)
            for x, y in (u.start_km, u.target_km):
                assert 0 <= x <= sc.region.width_km and 0 <= y <= sc.region.height_km


runner = CliRunner()


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=mutated(), as_json=st.booleans())
def test_cli_plan_on_fuzzed_files(tmp_path, data, as_json):
    src = tmp_path / ("s.json" if as_json else "s.yaml")
    out = tmp_path / "result.json"
    out.unlink(missing_ok=True)
    src.write_text(json.dumps(data) if as_json else yaml.safe_dump(data, allow_unicode=True),
                   encoding="utf-8")
    result = runner.invoke(app, ["plan", str(src), "--out", str(out), "--time-limit", "2",
                                 "--quiet"])
    assert result.exit_code in (0, 2), result.output
    assert "Traceback" not in result.output
    if result.exit_code == 2:
        lines = result.output.splitlines()
        assert 1 <= len(lines) <= MAX_ERRORS + 1
        assert all(line.startswith(f"error: {src}: ") for line in lines), lines
        assert not out.exists()
    else:
        assert json.loads(out.read_text())["format"] == "uavplan-result/1"


# -- examples hypothesis found, kept as regression cases ---------------------------------


def test_found_an_unknown_key_with_a_newline_stays_on_one_line():
    data = json.loads(json.dumps(VALID))
    data["uavs"][0]["\n"] = 0
    try:
        parse_scenario(data, "fuzz.yaml")
    except ScenarioError as e:
        assert str(e) == 'fuzz.yaml: uavs[0]."\\n": unknown key'
    else:
        raise AssertionError("an unknown key must be refused")


@pytest.mark.parametrize(("spacing", "width"), [(1e-300, 8.0), (1e-300, 1e300), (1.0, 1e300)])
def test_found_a_tiny_spacing_gives_a_short_message(spacing, width):
    """Hypothesis found spacing_km 1e-300: the node count was printed with 600 digits (and
    an infinite one would have overflowed)."""
    data = json.loads(json.dumps(VALID))
    data["region"].update(spacing_km=spacing, width_km=width)
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data, "fuzz.yaml")
    text = str(err.value)
    assert text.startswith("fuzz.yaml: region: ") and "more than 2,000,000" in text
    assert len(text) < 200
