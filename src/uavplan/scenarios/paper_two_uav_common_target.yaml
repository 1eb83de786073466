# The paper's experiment 3: two UAVs with a common target; pop-ups that barely touch the
# pre-planned paths. The paper gives no positions: these pop-ups are placed so that each
# reaches 0.5 km over one UAV's pre-planned path, and they appear while the UAVs are
# still far enough away to steer round them.
name: paper-two-uav-common-target
description: Two UAVs fly to one target; two pop-ups barely touch their pre-planned paths.
region: {width_km: 60, height_km: 70, spacing_km: 1.0}
threats:
  - {center_km: [52, 32], radius_km: 10, grade: 2}
  - {center_km: [36, 26], radius_km: 6, grade: 1.2}
  - {center_km: [22, 48], radius_km: 8, grade: 1.6}
  - {center_km: [26, 56], radius_km: 12, grade: 1.4}
  - {center_km: [30, 30], radius_km: 9, grade: 2}
popup_threats:
  - {center_km: [9.5, 50], radius_km: 5, grade: 2.5, appears_at_s: 20}
  - {center_km: [42.5, 52], radius_km: 5, grade: 2, appears_at_s: 20}
uavs:
  - {id: UAV-1, start_km: [6, 20], target_km: [30, 68], speed_mps: [200, 300]}
  - {id: UAV-2, start_km: [44, 20], target_km: [30, 68], speed_mps: [200, 300]}
planner: {algorithm: aco, heuristic: cost-to-go, seed: 1}
simulation: {dt_s: 1.0, sensor_range_km: 5}
