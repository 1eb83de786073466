# An uncertain threat: known threat 0 grows from 5 km to 9 km radius mid-mission (the
# paper's "uncertain" threats), so the UAV whose path skirts it replans.
name: threat-update
description: A known threat grows mid-mission and the team replans around its new size.
region: {width_km: 50, height_km: 50, spacing_km: 1.0}
threats:
  - {center_km: [25, 25], radius_km: 5, grade: 2}
  - {center_km: [12, 30], radius_km: 4, grade: 1.5}
threat_updates:
  - {threat: 0, at_s: 40, radius_km: 9}
uavs:
  - {id: UAV-1, start_km: [20, 4], target_km: [28, 46], speed_mps: [200, 300]}
  - {id: UAV-2, start_km: [34, 4], target_km: [36, 46], speed_mps: [200, 300]}
planner: {algorithm: aco, heuristic: cost-to-go, seed: 1}
simulation: {dt_s: 1.0, sensor_range_km: 5}
