# The paper's experiment 1: two UAVs from neighbouring nodes to one target. Only collision
# avoidance matters: the colonies' point pheromone keeps the two paths from sharing nodes
# (the common target excepted).
name: paper-two-uav-one-target
description: Two UAVs leave neighbouring nodes for one common target through the paper's threats.
region: {width_km: 60, height_km: 70, spacing_km: 1.0}
threats:
  - {center_km: [52, 32], radius_km: 10, grade: 2}
  - {center_km: [36, 26], radius_km: 6, grade: 1.2}
  - {center_km: [22, 48], radius_km: 8, grade: 1.6}
  - {center_km: [26, 56], radius_km: 12, grade: 1.4}
  - {center_km: [30, 30], radius_km: 9, grade: 2}
uavs:
  - {id: UAV-1, start_km: [10, 10], target_km: [40, 66], speed_mps: [200, 300]}
  - {id: UAV-2, start_km: [11, 10], target_km: [40, 66], speed_mps: [200, 300]}
planner: {algorithm: aco, heuristic: cost-to-go, seed: 1}
simulation: {dt_s: 1.0, sensor_range_km: 5}
