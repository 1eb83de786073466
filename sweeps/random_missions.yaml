# Whole missions (pre-plan, pop-up threats, replanning) on random scenarios like the paper's:
# seed k is both the random scenario and the planner's seed, so every grid point flies the
# same twenty missions.
# uavplan sweep sweeps/random_missions.yaml --out random_missions.parquet
name: random-missions
description: Max-Min ACO against the classic Ant System, with both heuristics, on 20 missions.
generator:
  region: {width_km: [40, 60], height_km: [50, 70], spacing_km: 1.0}
  uavs: [2, 4]
  threats: [3, 6]
  radius_km: [4, 8]
  popups: [1, 2]
  popup_time_s: [10, 60]
  speed_mps: [200, 300]
  planner: {ants: 10, iterations: 10}
  simulation: {dt_s: 1.0, sensor_range_km: 5}
run: mission
grid:
  algorithm: [aco, ant-system]
  heuristic: [cost-to-go, paper]
seeds: 20
