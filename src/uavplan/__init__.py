"""uavplan: coordinated multi-UAV trajectory planning and replanning with Max-Min ACO.

Importing uavplan sets up numba's threads before numba's threading runtime loads (see
:mod:`uavplan._runtime`): waiting threads sleep instead of spinning against other work,
and there are as many threads as CPUs the process may use (affinity mask, cgroup quota).
The user's own ``NUMBA_NUM_THREADS``, ``OMP_WAIT_POLICY``, ``GOMP_SPINCOUNT`` or
``KMP_BLOCKTIME`` win. :data:`RUNTIME` says what was found and done.
"""

from . import _runtime

__version__ = "0.1.0"

#: What the runtime set-up at import found and did (:class:`uavplan._runtime.RuntimeSetup`).
RUNTIME: _runtime.RuntimeSetup = _runtime.configure()
