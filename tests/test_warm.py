"""The kernels a mission needs, compiled or loaded before its clock starts, and the helper
process that compiles half of them on a first run."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from uavplan import _warm
from uavplan.scenario import builtin_scenario

#: In a fresh process: the uavplan kernels loaded or compiled by a mission after warm_up.
_LOADED_AFTER_WARM_UP = """
import json, sys
from numba.core.dispatcher import Dispatcher
from uavplan import _warm
from uavplan.mission import simulate
from uavplan.scenario import builtin_scenario

def loads():
    out = {}
    for name, mod in list(sys.modules.items()):
        if name.startswith("uavplan"):
            for attr, v in list(vars(mod).items()):
                if isinstance(v, Dispatcher):
                    st = v.stats
                    out[name + "." + attr] = (sum(st.cache_hits.values())
                                              + sum(st.cache_misses.values()))
    return out

scenario = builtin_scenario(sys.argv[1])
_warm.warm_up(scenario)
before = loads()
simulate(scenario)
after = loads()
print(json.dumps(sorted(k for k, n in after.items() if n != before.get(k, 0))))
"""


@pytest.mark.parametrize("name", ["paper_three_uav", "small_fixed_wing"])
def test_a_mission_loads_no_kernel_after_the_warm_up(name):
    """Every kernel the mission runs (pre-plan, replans, repair) was compiled or loaded by
    warm_up, with the argument types the mission gives it: none is loaded later."""
    done = subprocess.run([sys.executable, "-c", _LOADED_AFTER_WARM_UP, name],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout.strip().splitlines()[-1]) == []


def _fake_helper(monkeypatch, tmp_path, first_run: bool, code: str):
    marker = tmp_path / "helper-ran.json"
    monkeypatch.setattr(_warm, "HELPER", (sys.executable, "-c", code, str(marker)))
    monkeypatch.setattr(_warm, "first_run", lambda settings: first_run)
    monkeypatch.setattr(_warm, "usable_cpus", lambda: 2)
    return marker


_WRITES_ITS_ARGS = ("import json, sys; open(sys.argv[1], 'w').write(sys.argv[2]); "
                    "sys.exit(3)")


def test_a_first_run_starts_the_helper_and_survives_its_failure(monkeypatch, tmp_path):
    """On a first run the helper gets the planner settings; one that fails (exit 3) leaves
    its kernels to this process, and warm_up still completes."""
    scenario = builtin_scenario()
    marker = _fake_helper(monkeypatch, tmp_path, True, _WRITES_ITS_ARGS)
    _warm.warm_up(scenario, algorithm="ant-system", helper=True)
    sent = json.loads(marker.read_text())
    assert sent["algorithm"] == "ant-system"
    assert sent["ants"] == scenario.planner.ants


@pytest.mark.parametrize("first_run, helper, cpus", [(False, True, 2), (True, False, 2),
                                                     (True, True, 1)])
def test_no_helper_on_a_warm_cache_one_cpu_or_when_not_asked(monkeypatch, tmp_path,
                                                             first_run, helper, cpus):
    marker = _fake_helper(monkeypatch, tmp_path, first_run, _WRITES_ITS_ARGS)
    monkeypatch.setattr(_warm, "usable_cpus", lambda: cpus)
    _warm.warm_up(builtin_scenario(), helper=helper)
    assert not marker.exists()


def test_the_helper_compiles_its_group_from_the_settings_it_is_given():
    settings = builtin_scenario().planner.model_dump_json()
    done = subprocess.run([*_warm.HELPER, settings], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, done.stderr
