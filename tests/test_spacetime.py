"""The space-time kernels (occupancy grid, schedules in time, timed search) agree with their
slow twins, and timetables keep the departure, the arrival and the speed bounds."""

from __future__ import annotations

import math

import naive
import numpy as np
import pytest

from uavplan import _search as S
from uavplan import _spacetime as ST
from uavplan import separation as sep
from uavplan.mesh import Mesh
from uavplan.retiming import Timetable, _knots, schedule_team
from uavplan.smoothing import smooth_path
from uavplan.threats import ThreatDisc


def _grid(samples, radius, extent=30.0):
    n = int(math.ceil(2 * extent / radius))
    grid = ST.new_grid(-extent, -extent, radius, n, n, len(samples) + 1, 0.0, 7.0, 15)
    for owner in sorted({int(o) for *_, o in samples}):
        mine = np.array([[t, x, y] for t, x, y, o in samples if int(o) == owner])
        ST.add_samples(*grid, mine, float(owner))
    return grid


def _random_samples(rng, n, owners=3):
    return [(float(rng.uniform(0, 100)), float(rng.uniform(-10, 10)),
             float(rng.uniform(-10, 10)), int(rng.integers(owners))) for _ in range(n)]


def test_blocked_times_are_the_samples_near_a_point():
    rng = np.random.default_rng(0)
    samples = _random_samples(rng, 400)
    grid = _grid(samples, 1.5)
    for _ in range(50):
        px, py = rng.uniform(-9, 9, 2)
        skip = rng.random(3) < 0.3
        got, m = ST._blocked_times(*grid, px, py, 1.5, 0.5, skip, -np.inf, np.inf,
                                   np.empty((4, 2)))
        want = naive.blocked_times(samples, px, py, 1.5, skip)
        assert np.all(np.diff(got[:m, 0]) >= 0)  # sorted by their start
        assert _union(got[:m]) == _union([(t - 0.5, t + 0.5) for t in want])


def _union(spans):
    """The union of time spans, as its disjoint intervals."""
    out = []
    for a, b in sorted(map(tuple, spans)):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def _crossing_samples(t_cross, v_mps=250.0, step=0.5):
    """A UAV flying north along x = 0 through (0, 0) at ``t_cross``."""
    t = np.arange(t_cross - 60.0, t_cross + 60.0, step)
    return [(float(ti), 0.0, float((ti - t_cross) * v_mps / 1000.0), 1) for ti in t]


@pytest.mark.parametrize("t_cross", [20.0, 40.0, 60.0, 75.0])
@pytest.mark.parametrize(("vmin", "vmax"), [(200.0, 300.0), (245.0, 255.0)])
def test_schedule_avoids_the_blocked_times_or_says_none_exists(t_cross, vmin, vmax):
    """A UAV flying east along y = 0 through a north-bound one: the kernel's schedule
    passes every knot unblocked within its speed bounds, and it finds one exactly when the
    twin says one exists."""
    path = smooth_path([(-15.0, 0.0), (15.0, 0.0)], 0.5)
    s = _knots(path, 0.25)
    xy = path.at(s)
    samples = _crossing_samples(t_cross)
    grid = _grid(samples, 1.2)
    t_arr = 30_000.0 / 250.0
    lo, hi = np.full(len(s) - 1, vmin), np.full(len(s) - 1, vmax)
    skip = np.zeros((len(s), 2), dtype=np.bool_)
    times = ST.schedule(s, xy, lo, hi, 0.0, t_arr, *grid, 1.2, 0.5, skip)
    feasible = naive.schedule_feasible(s, xy, lo, hi, 0.0, t_arr, samples, 1.2, 0.5, skip)
    assert bool(len(times)) == feasible
    if feasible:
        assert times[0] == 0.0 and times[-1] == t_arr
        v = np.diff(s) * 1000.0 / np.diff(times)
        assert np.all(v >= vmin * (1 - 1e-9)) and np.all(v <= vmax * (1 + 1e-9))
        for k in range(1, len(s)):
            near = naive.blocked_times(samples, *xy[k], 1.2, skip[k])
            assert all(abs(t - times[k]) >= 0.5 - 1e-9 for t in near)


def test_schedule_keeps_constant_speed_when_nothing_is_in_the_way():
    path = smooth_path([(0.0, 0.0), (10.0, 0.0), (20.0, 6.0)], 0.5)
    s = _knots(path, 0.25)
    grid = _grid([(0.0, 50.0, 50.0, 0)], 1.2, extent=60.0)
    t_arr = path.length_km * 1000.0 / 260.0
    times = ST.schedule(s, path.at(s), np.full(len(s) - 1, 200.0), np.full(len(s) - 1, 300.0),
                        0.0, t_arr, *grid, 1.2, 0.5, np.zeros((len(s), 1), dtype=np.bool_))
    v = np.diff(s) * 1000.0 / np.diff(times)
    assert np.allclose(v, 260.0, rtol=1e-9)


def test_timed_search_matches_the_twin():
    mesh = Mesh(12, 10, 1.0, [ThreatDisc(6.0, 4.0, 2.0, 1.5)], keep_out_per_km=1000.0)
    rng = np.random.default_rng(3)
    searched = 0
    for _ in range(16):
        start, target = (int(x) for x in rng.choice(mesh.n_nodes, 2, replace=False))
        samples = _random_samples(rng, 120, owners=2)
        samples = [(t / 3.0, x / 2 + 6, y / 2 + 5, o) for t, x, y, o in samples]
        grid = _grid(samples, 1.5)
        h = S.node_cost_to_go(mesh.neighbor, mesh.cost, target,
                              np.zeros(mesh.n_nodes, dtype=np.bool_))
        skip = np.zeros(2, dtype=np.bool_)
        path = ST.timed_astar(mesh.neighbor, mesh.cost, mesh.step_km, mesh.nx,
                              mesh.spacing_km, h, start, -1, target, 1, 0.0, 4.0, *grid,
                              1.5, 0.4, skip, skip, skip, 0.0, 10**7, 1.5, 0.0,
                              ST.search_work(mesh.n_nodes))
        want = naive.timed_path_cost(mesh.neighbor, mesh.cost, mesh.step_km, mesh.nx,
                                     mesh.spacing_km, start, -1, target, 1, 0.0, 4.0,
                                     samples, 1.5, 0.4)
        if not math.isfinite(want):
            assert len(path) == 0
            continue
        searched += 1
        assert path[0] == start and path[-1] == target
        assert naive.path_cost(mesh.cost, path, mesh.nx) == pytest.approx(want, rel=1e-12)
    assert searched >= 4


def _crossers(dt_s):
    """Two UAVs crossing at (0, 0): east-bound at 250 m/s, north-bound ``dt_s`` later."""
    east = smooth_path([(-20.0, 0.0), (20.0, 0.0)], 0.5)
    north = smooth_path([(0.0, -20.0 - dt_s * 0.25), (0.0, 20.0)], 0.5)
    return [east, north]


@pytest.mark.parametrize("dt_s", [0.0, 60.0])
def test_two_crossing_uavs_are_separated_in_time_only_when_they_meet(dt_s):
    trajs = _crossers(dt_s)
    arrivals = [t.length_km * 4.0 for t in trajs]  # 250 m/s, the same departure
    before = [Timetable.constant(t.length_km, 0.0, a) for t, a in zip(trajs, arrivals,
                                                                        strict=True)]
    met = sep.check_team([b.motion(t) for b, t in zip(before, trajs, strict=True)], 1.0)
    tables, failed = schedule_team(trajs, [0.0, 0.0], arrivals, [(200.0, 300.0)] * 2, 1.0)
    after = sep.check_team([b.motion(t) for b, t in zip(tables, trajs, strict=True)], 1.0)
    assert not failed and not after.violations
    assert after.min_separation_km >= 1.0 - 1e-9
    if dt_s:
        assert not met.violations
        assert all(t.changes == 0 for t in tables)  # left as they are: no detour, no change
    else:
        assert met.violations and sum(t.changes for t in tables) > 0
    for t, a, tr in zip(tables, arrivals, trajs, strict=True):
        assert t.t_s[0] == 0.0 and t.t_s[-1] == a and t.s_km[-1] == tr.length_km
        assert t.fits(200.0, 300.0)
