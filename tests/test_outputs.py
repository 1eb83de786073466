"""Reading result and mission files: the check at the boundary and what readers ask."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
from samples import SMALL

from uavplan.outputs import (
    check_output,
    final_plans,
    load_output,
    mission_warnings,
    plan_warnings,
    threats_at,
    uav_rows,
)
from uavplan.scenario import ScenarioError


def test_results_and_missions_real_and_hand_made_pass_the_check(
    result_data, mission_data, hand_mission_data
):
    for data in (result_data, mission_data, hand_mission_data):
        assert check_output(data) is data


def _broken(result_data, mission_data):
    def edit(data, fn):
        d = copy.deepcopy(data)
        fn(d)
        return d

    return [
        ([1, 2], "not a JSON object"),
        ({"scenario": "x"}, "format is missing"),
        (edit(result_data, lambda d: d.update(format="geojson")), "format is 'geojson'"),
        (edit(result_data, lambda d: d.pop("uavs")), "uavs: Field required"),
        (edit(result_data, lambda d: d["uavs"][1].pop("smoothed_km")),
         "uavs[1].smoothed_km: Field required"),
        (edit(result_data, lambda d: d["uavs"][0].update(waypoints_km=[[1, 2, 3]])),
         "uavs[0].waypoints_km[0]"),
        (edit(result_data, lambda d: d.pop("scenario_data")), "missing key 'scenario_data'"),
        (edit(result_data, lambda d: d["scenario_data"]["region"].update(width_km=-1)),
         "scenario_data: region.width_km"),
        (edit(mission_data, lambda d: d.update(plans=[])), "plans: List should have at least"),
        (edit(mission_data, lambda d: d["uavs"][0].update(track=[[0, 1, 2]])),
         "uavs[0].track[0]"),
        (edit(mission_data, lambda d: d["events"][0].pop("kind")),
         "events[0].kind: Field required"),
        (edit(mission_data, lambda d: d["plans"][1]["uavs"][0].pop("id")),
         "plans[1].uavs[0].id: Field required"),
    ]


def test_files_that_are_not_uavplan_outputs_get_one_line_naming_the_field(
    result_data, mission_data
):
    for data, words in _broken(result_data, mission_data):
        with pytest.raises(ScenarioError) as err:
            check_output(data, "in.json")
        msg = str(err.value)
        assert msg.startswith("in.json") and words in msg and "\n" not in msg, msg


def test_load_output_reads_files_and_rejects_scenarios_and_garbage(tmp_path, files):
    assert load_output(files / "mission.json")["format"] == "uavplan-mission/1"
    (tmp_path / "sc.yaml").write_text(json.dumps(SMALL))
    (tmp_path / "bad.json").write_text("{not json")
    for name in ("sc.yaml", "bad.json", "missing.json"):
        with pytest.raises(ScenarioError, match=name):
            load_output(tmp_path / name)


def test_final_plan_of_each_uav_is_its_last_replan(hand_mission_data, result_data):
    finals = final_plans(hand_mission_data)
    assert list(finals) == ["UAV-1", "UAV-2"]
    for plan, u in finals.values():
        assert plan["replan"] == 1 and u["departure_s"] == 10.0
    assert all(plan is result_data for plan, _ in final_plans(result_data).values())


def test_threats_follow_updates_and_detections(mission_data):
    before, after = threats_at(mission_data, 19.0), threats_at(mission_data)
    assert before[0]["radius_km"] == 3.0 and after[0]["radius_km"] == 4.0
    assert [t["popup"] for t in after] == [False, True]
    assert after[1]["detected_s"] is not None


def test_uav_rows_report_the_flown_numbers_of_a_mission(mission_data, result_data):
    rows = uav_rows(mission_data)
    for row, u in zip(rows, mission_data["uavs"], strict=True):
        xy = np.asarray(u["track"])[:, 1:3]
        assert row["length_km"] == pytest.approx(np.hypot(*np.diff(xy, axis=0).T).sum())
        assert row["arrival_s"] == u["arrival_s"] and row["threat"] == u["threat_flown"]
        assert row["eta_s"] == mission_data["plans"][-1]["eta_s"]
    for row, u in zip(uav_rows(result_data), result_data["uavs"], strict=True):
        assert row["length_km"] == u["flown_length_km"] and row["speed_mps"] == u["speed_mps"]


def test_uav_rows_add_up_holding_loops_and_km_inside_threats_over_the_plans(hand_mission_data):
    data = copy.deepcopy(hand_mission_data)
    pre, re = (p["uavs"][0] for p in data["plans"])
    pre.update(hold={"loops": 2, "radius_km": 0.5, "clockwise": False}, inside_threat_km=0.25)
    re.update(hold={"loops": 1, "radius_km": 0.5, "clockwise": True}, inside_threat_km=1.5)
    check_output(data)
    rows = {r["id"]: r for r in uav_rows(data)}
    assert rows["UAV-1"]["hold_loops"] == 3 and rows["UAV-1"]["inside_threat_km"] == 1.75
    other = [u for p in data["plans"] for u in p["uavs"] if u["id"] == "UAV-2"]
    assert rows["UAV-2"]["hold_loops"] == sum((u["hold"] or {}).get("loops", 0) for u in other)
    assert rows["UAV-2"]["inside_threat_km"] == pytest.approx(
        sum(u["inside_threat_km"] for u in other))


@pytest.mark.parametrize(("status", "planner_status", "words"), [
    ("ok", "approximate", []),
    ("ok", "timeout", ["planner_status timeout"]),
    ("timeout", "timeout", ["deadline (status timeout)"]),
    ("infeasible", "exact", ["status infeasible"]),
    ("no_simultaneous_arrival", "timeout", ["status no_simultaneous_arrival",
                                            "planner_status timeout"]),
    ("strange", None, ["status strange"]),
])
def test_plan_warnings_are_the_notes_then_what_the_status_means(
        result_data, status, planner_status, words):
    plan = {**result_data, "notes": ["UAV-1: a note"], "status": status,
            "planner_status": planner_status}
    warnings = plan_warnings(plan)
    assert warnings[0] == "UAV-1: a note" and len(warnings) == 1 + len(words)
    for line, word in zip(warnings[1:], words, strict=True):
        assert word in line


def test_mission_warnings_belong_to_the_replan_event_that_made_their_plan(hand_mission_data):
    data = copy.deepcopy(hand_mission_data)
    data["plans"][0]["notes"] = ["before take-off"]
    data["plans"][1]["notes"] = ["UAV-2 holds", "UAV-1 crosses a threat"]
    # a UAV's own replan event (its replanning failed) comes before the team's
    data["events"].insert(1, {**data["events"][1], "uav": "UAV-1", "eta_s": None,
                              "detail": "replanning failed"})
    check_output(data)
    team = next(k for k, e in enumerate(data["events"])
                if e["kind"] == "replan" and e["uav"] is None)
    assert team == 2
    assert mission_warnings(data) == [
        (None, "pre-plan: before take-off"),
        (team, "replan 1: UAV-2 holds"),
        (team, "replan 1: UAV-1 crosses a threat"),
    ]


def test_notes_that_are_not_a_list_of_text_are_refused(result_data):
    with pytest.raises(ScenarioError, match="notes"):
        check_output({**result_data, "notes": "hold"}, "in.json")
