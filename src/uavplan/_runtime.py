"""numba's threads, set up once at ``import uavplan``, before numba's threading runtime loads.

Two settings, each made only where the user's environment does not make it already:

- **Waits never spin against other work.** numba's ``omp`` threading layer (GNU OpenMP
  here) busy-waits about 300,000 spins (a few ms) at every barrier and between kernels
  by default: on a machine whose other cores are busy the waiting thread keeps a core
  the working one needs, and a plan took 40 times as long on 2 threads as on one.
  uavplan sets ``OMP_WAIT_POLICY=PASSIVE`` (a waiting thread sleeps) and
  ``GOMP_SPINCOUNT`` to :data:`GOMP_SPINS` (GNU OpenMP spins that many pauses first,
  none when it has more threads than CPUs, so that parallel sections in quick
  succession do not each pay a thread's wake-up; other OpenMP runtimes sleep at once).
  Any of ``OMP_WAIT_POLICY``, ``GOMP_SPINCOUNT`` or ``KMP_BLOCKTIME`` set by the user
  keeps all three as the user has them.
- **As many threads as CPUs the process may use**: its affinity mask, bounded by a
  cgroup CPU quota (rounded up), as ``NUMBA_NUM_THREADS`` unless the user set it. It is
  also the size of uavplan's own thread pool (:func:`uavplan._search.on_threads`), on
  which the colonies and their searches run: uavplan's own kernels use no numba
  parallel section, so the wait settings serve numba code of the user's in the process.

The settings go into ``os.environ``, where the runtimes read them (and numba again at
every compilation), so child processes inherit them; :data:`MARK` lists the ones uavplan
made, so that uavplan in a child process (whose CPUs may differ) makes its own in their
place. numba's threading layer is numba's choice (``NUMBA_THREADING_LAYER``).

When numba was imported first, its threads may not have started yet: then all of this
still applies (numba's thread count is updated). When they have, it is too late, nothing
is changed and a :class:`RuntimeWarning` says so.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from dataclasses import dataclass
from pathlib import Path

__all__ = ["GOMP_SPINS", "MARK", "RuntimeSetup", "configure", "cgroup_cpu_limit",
           "usable_cpus"]

#: GNU OpenMP's spins before a waiting thread sleeps (a spin is one ``pause``: some
#: microseconds in all). Longer spins kept more of the idle speed-up of short parallel
#: sections and cost more next to other work (``benchmarks/bench_threading.py``).
GOMP_SPINS = 1000
#: Variables that say how waiting OpenMP threads behave; one set by the user keeps all.
WAIT_VARS = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME")
#: The variable listing, as ``NAME=VALUE`` words, the settings uavplan made itself.
MARK = "UAVPLAN_RUNTIME_SET"


@dataclass(frozen=True)
class RuntimeSetup:
    """What :func:`configure` found and did.

    ``made`` are the settings uavplan made, ``kept`` the user's own that it respected
    (names and values). ``numba_first`` is ``"no"``, ``"imported"`` (numba was imported
    before uavplan, its threads not started: the settings still apply) or ``"started"``
    (too late: nothing was made).
    """

    usable_cpus: int
    made: dict[str, str]
    kept: dict[str, str]
    numba_first: str


def _cgroup_dirs(base: Path, path: str) -> list[Path]:
    """``base/path`` and its parents up to ``base``: a quota of any of them applies. In a
    container the process's own cgroup is often mounted at ``base`` itself."""
    d = base / path.strip("/")
    out = [d]
    while d != base and base in d.parents:
        d = d.parent
        out.append(d)
    return out


def _read_quota(path: Path) -> float | None:
    """CPUs of a v2 ``cpu.max`` (``"max 100000"`` or ``"QUOTA PERIOD"``) or of a v1 folder's
    ``cpu.cfs_quota_us`` (``-1`` for none) and ``cpu.cfs_period_us``."""
    try:
        if path.name == "cpu.max":
            quota, period = path.read_text().split()[:2]
        else:
            quota = (path / "cpu.cfs_quota_us").read_text().strip()
            period = (path / "cpu.cfs_period_us").read_text().strip()
        if quota == "max" or int(quota) <= 0 or int(period) <= 0:
            return None
        return int(quota) / int(period)
    except (OSError, ValueError):
        return None


def cgroup_cpu_limit(root: Path = Path("/")) -> float | None:
    """The CPUs' worth of time a cgroup quota allows this process, or ``None`` for none.

    cgroup v2 (``cpu.max``) and v1 (``cpu.cfs_quota_us`` / ``cpu.cfs_period_us``), in the
    process's own cgroup (``/proc/self/cgroup``) and its parents; the smallest wins.
    ``root`` is the file system's root (tests give a folder).
    """
    try:
        lines = (root / "proc/self/cgroup").read_text().splitlines()
    except OSError:
        return None
    base = root / "sys/fs/cgroup"
    found = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        _, controllers, path = parts
        if not controllers:  # v2: "0::/path"
            found += [_read_quota(d / "cpu.max") for d in _cgroup_dirs(base, path)]
        elif "cpu" in controllers.split(","):
            for mount in dict.fromkeys(("cpu", "cpu,cpuacct", "cpuacct,cpu", controllers)):
                found += [_read_quota(d) for d in _cgroup_dirs(base / mount, path)]
    return min((q for q in found if q is not None), default=None)


def usable_cpus(root: Path = Path("/")) -> int:
    """CPUs this process may really use: its affinity mask, bounded by a cgroup CPU quota
    rounded up (a quota of 1.5 CPUs gives 2)."""
    try:
        n = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # no affinity masks on this platform
        n = os.cpu_count() or 1
    quota = cgroup_cpu_limit(root)
    if quota is not None:
        n = min(n, max(1, math.ceil(quota)))
    return n


def _numba_state() -> str:
    if "numba" not in sys.modules:
        return "no"
    from numba.np.ufunc import parallel

    return "started" if getattr(parallel, "_is_initialized", False) else "imported"


def configure() -> RuntimeSetup:
    """Make uavplan's threading settings in ``os.environ`` where the user has not made
    them; see the module's docstring."""
    env = os.environ
    inherited = dict(w.split("=", 1) for w in env.get(MARK, "").split() if "=" in w)

    def users(name: str) -> bool:
        return name in env and inherited.get(name) != env[name]

    cpus = usable_cpus()
    wanted = {}
    if not any(users(v) for v in WAIT_VARS):
        wanted.update(OMP_WAIT_POLICY="PASSIVE", GOMP_SPINCOUNT=str(GOMP_SPINS))
    if not users("NUMBA_NUM_THREADS"):
        wanted["NUMBA_NUM_THREADS"] = str(cpus)
    kept = {v: env[v] for v in (*WAIT_VARS, "NUMBA_NUM_THREADS") if users(v)}
    state = _numba_state()
    if state == "started":
        if wanted:
            warnings.warn(
                "numba's threads were started before uavplan was imported, so uavplan's "
                "thread settings (" + " ".join(f"{k}={v}" for k, v in wanted.items()) +
                ") do not apply: import uavplan first, or set them in the environment",
                RuntimeWarning, stacklevel=3)
        return RuntimeSetup(cpus, {}, kept, state)
    for name in inherited:  # a parent's settings this process does not make again
        if name not in wanted and not users(name):
            env.pop(name, None)
    env.update(wanted)
    env[MARK] = " ".join(f"{k}={v}" for k, v in wanted.items())
    if state == "imported":  # numba read NUMBA_NUM_THREADS at its import: again
        from numba.core import config
        from numba.np.ufunc import parallel

        config.reload_config()
        parallel.NUM_THREADS = config.NUMBA_NUM_THREADS
    return RuntimeSetup(cpus, wanted, kept, state)
