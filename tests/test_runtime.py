"""numba's threads as ``import uavplan`` sets them up, the CPUs a process may use, the
loaded benchmark's background process and the CLI's compile notice."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from uavplan import _runtime, bench

#: What a child process prints: uavplan's set-up, the environment and numba's threads.
_REPORT = """
import json, os, uavplan, numba
print(json.dumps({"made": uavplan.RUNTIME.made, "kept": uavplan.RUNTIME.kept,
                  "numba_first": uavplan.RUNTIME.numba_first,
                  "env": {k: os.environ.get(k) for k in
                          ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "NUMBA_NUM_THREADS")},
                  "config": numba.config.NUMBA_NUM_THREADS,
                  "threads": numba.get_num_threads(),
                  "layer": numba.threading_layer()}))
"""
_VARS = (*_runtime.WAIT_VARS, "NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER", _runtime.MARK)


def clean_env(**changes) -> dict:
    """This process's environment without the threading settings (this process's uavplan
    made some), with ``changes``."""
    env = {k: v for k, v in os.environ.items() if k not in _VARS}
    env.update(changes)
    return env


def child(code: str, env: dict, before: str = "") -> dict:
    proc = subprocess.run([sys.executable, "-c", before + code], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.splitlines()[-1])


def test_import_sets_a_wait_that_does_not_spin_and_one_thread_per_usable_cpu():
    got = child(_REPORT, clean_env())
    cpus = str(_runtime.usable_cpus())
    assert got["env"] == {"OMP_WAIT_POLICY": "PASSIVE",
                          "GOMP_SPINCOUNT": str(_runtime.GOMP_SPINS),
                          "NUMBA_NUM_THREADS": cpus}
    assert got["made"] == got["env"] and got["kept"] == {}
    assert got["config"] == got["threads"] == int(cpus)
    assert got["numba_first"] == "no"


def test_the_users_own_settings_win():
    got = child(_REPORT, clean_env(OMP_WAIT_POLICY="active", NUMBA_NUM_THREADS="1"))
    assert got["env"] == {"OMP_WAIT_POLICY": "active", "GOMP_SPINCOUNT": None,
                          "NUMBA_NUM_THREADS": "1"}
    assert got["kept"] == {"OMP_WAIT_POLICY": "active", "NUMBA_NUM_THREADS": "1"}
    assert got["made"] == {} and got["threads"] == 1
    got = child(_REPORT, clean_env(GOMP_SPINCOUNT="0"))  # one wait setting keeps them all
    assert got["env"]["OMP_WAIT_POLICY"] is None and got["env"]["GOMP_SPINCOUNT"] == "0"
    assert got["made"] == {"NUMBA_NUM_THREADS": str(_runtime.usable_cpus())}


#: CPU seconds the process spends in 100 pauses of 5 ms, each after a parallel kernel.
_IDLE_CPU = """
import json, time, numpy as np, uavplan
from numba import njit, prange

@njit(parallel=True)
def fill(a):
    for i in prange(a.shape[0]):
        a[i] = 1.0

a = np.empty(32_000, np.float32)
fill(a)
cpu_s = 0.0
for _ in range(100):
    fill(a)
    t = time.process_time()
    time.sleep(0.005)
    cpu_s += time.process_time() - t
print(json.dumps({"cpu_s": cpu_s}))
"""


@pytest.mark.slow
def test_waiting_threads_sleep_soon_unless_the_user_asks_them_to_spin():
    """After a kernel, numba's idle thread sleeps within a short spin; with GNU OpenMP's
    default the user asks for (300,000 spins, ms) it keeps a core busy far longer."""
    if _runtime.usable_cpus() < 2:
        pytest.skip("one CPU: numba has one thread, nothing waits")
    omp = {"NUMBA_THREADING_LAYER": "omp"}
    ours = child(_IDLE_CPU, clean_env(**omp))["cpu_s"]
    spinning = child(_IDLE_CPU, clean_env(**omp, GOMP_SPINCOUNT="300000"))["cpu_s"]
    assert 5 * ours < spinning


def test_one_cpu_in_the_affinity_mask_gives_one_thread():
    first = min(os.sched_getaffinity(0))
    pin = f"import os; os.sched_setaffinity(0, {{{first}}})\n"
    got = child(_REPORT, clean_env(), before=pin)
    assert got["threads"] == got["config"] == 1 and got["env"]["NUMBA_NUM_THREADS"] == "1"
    # the settings a parent's uavplan made are made again, for this process's CPUs
    inherited = dict(os.environ, NUMBA_NUM_THREADS="2", OMP_WAIT_POLICY="PASSIVE",
                     GOMP_SPINCOUNT="7")
    inherited[_runtime.MARK] = "NUMBA_NUM_THREADS=2 OMP_WAIT_POLICY=PASSIVE GOMP_SPINCOUNT=7"
    got = child(_REPORT, inherited, before=pin)
    assert got["threads"] == 1 and got["env"]["GOMP_SPINCOUNT"] == str(_runtime.GOMP_SPINS)


def test_numba_imported_first_still_gets_the_settings_until_its_threads_start():
    first = min(os.sched_getaffinity(0))
    pin = f"import os; os.sched_setaffinity(0, {{{first}}})\nimport numba\n"
    got = child(_REPORT, clean_env(), before=pin)
    assert got["numba_first"] == "imported"
    assert got["threads"] == got["config"] == 1 and got["env"]["OMP_WAIT_POLICY"] == "PASSIVE"
    started = pin + "numba.get_num_threads()\nimport warnings\nwarnings.simplefilter('error')\n"
    proc = subprocess.run([sys.executable, "-c", started + "import uavplan"], env=clean_env(),
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0 and "RuntimeWarning" in proc.stderr
    assert "import uavplan first" in proc.stderr


# -- CPUs of a cgroup quota ---------------------------------------------------------------------


def fake_root(tmp_path, cgroup: str, files: dict):
    (tmp_path / "proc/self").mkdir(parents=True)
    (tmp_path / "proc/self/cgroup").write_text(cgroup)
    for rel, text in files.items():
        path = tmp_path / "sys/fs/cgroup" / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return tmp_path


@pytest.mark.parametrize(("cgroup", "files", "cpus"), [
    ("0::/\n", {"cpu.max": "150000 100000\n"}, 1.5),
    ("0::/\n", {"cpu.max": "max 100000\n"}, None),
    # the process's own group and a parent's: the smaller quota applies
    ("0::/app/job\n", {"app/cpu.max": "50000 100000\n", "app/job/cpu.max": "max 100000\n"},
     0.5),
    # a container's own group mounted at the root, the host's path in /proc/self/cgroup
    ("0::/docker/abc\n", {"cpu.max": "200000 100000\n"}, 2.0),
    ("3:cpu,cpuacct:/\n", {"cpu,cpuacct/cpu.cfs_quota_us": "300000\n",
                           "cpu,cpuacct/cpu.cfs_period_us": "100000\n"}, 3.0),
    ("1:cpu:/\n", {"cpu/cpu.cfs_quota_us": "-1\n", "cpu/cpu.cfs_period_us": "100000\n"}, None),
    ("1:cpu:/\n", {}, None),
])
def test_cgroup_cpu_quota(tmp_path, cgroup, files, cpus):
    root = fake_root(tmp_path, cgroup, files)
    assert _runtime.cgroup_cpu_limit(root) == cpus


def test_usable_cpus_rounds_a_quota_up_and_keeps_to_the_affinity_mask(tmp_path):
    affinity = len(os.sched_getaffinity(0))
    half = fake_root(tmp_path / "a", "0::/\n", {"cpu.max": "50000 100000\n"})
    assert _runtime.usable_cpus(half) == 1
    many = fake_root(tmp_path / "b", "0::/\n", {"cpu.max": "6400000 100000\n"})
    assert _runtime.usable_cpus(many) == affinity
    assert _runtime.usable_cpus(tmp_path / "none") == affinity


# -- the loaded benchmark's background process ----------------------------------------------------


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_the_background_load_ends_with_its_block_whatever_ends_the_block(error):
    with pytest.raises(error), bench.cpu_load() as proc:
        assert proc.poll() is None  # running
        raise error("inside the loaded block")
    assert proc.returncode is not None  # ended and reaped: no process left behind


def test_the_background_load_ends_itself_after_its_limit():
    proc = subprocess.Popen([sys.executable, "-c", bench._BUSY_LOOP, "0.5"],
                            stdout=subprocess.DEVNULL)
    try:
        assert proc.wait(timeout=60) == 0
    finally:
        proc.kill()


# -- the compile notice --------------------------------------------------------------------------


def uavplan_cli(args, cache, tmp_path):
    env = clean_env(NUMBA_CACHE_DIR=str(cache))
    return subprocess.run([sys.executable, "-m", "uavplan", *args], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=900)


@pytest.mark.slow
def test_compile_notice_on_stderr_on_a_cold_cache_only(tmp_path):
    plan = ["plan", "paper_three_uav", "--algorithm", "exact", "--force"]
    cold, quiet_cache = tmp_path / "cold", tmp_path / "quiet"
    first = uavplan_cli(plan, cold, tmp_path)
    assert first.returncode == 0, first.stderr
    assert "compiling kernels, first run only" in first.stderr
    assert "compiling" not in first.stdout
    again = uavplan_cli(plan, cold, tmp_path)
    assert again.returncode == 0 and "compiling" not in again.stderr + again.stdout
    quiet = uavplan_cli([*plan, "--quiet"], quiet_cache, tmp_path)
    assert quiet.returncode == 0 and quiet.stdout == quiet.stderr == ""
    assert any(quiet_cache.rglob("*.nbi"))  # it did compile
