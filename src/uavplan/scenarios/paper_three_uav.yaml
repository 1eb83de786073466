# The paper's main experiment (Duan et al. 2009, section 4): Tables 1, 2 and 4.
# Pop-ups are timed so that the UAVs meet them in flight, as in the paper's Fig. 18.
name: paper-three-uav
description: >
  Three UAVs cross a 60 x 70 km battlefield with five known threats (Table 1) to three
  targets (Table 2); two pop-up threats (Table 4) appear in flight and force replanning.
region: {width_km: 60, height_km: 70, spacing_km: 1.0}
cost: {threat_weight: 0.75}
threats:
  - {center_km: [52, 32], radius_km: 10, grade: 2}
  - {center_km: [36, 26], radius_km: 6, grade: 1.2}
  - {center_km: [22, 48], radius_km: 8, grade: 1.6}
  - {center_km: [26, 56], radius_km: 12, grade: 1.4}
  - {center_km: [30, 30], radius_km: 9, grade: 2}
popup_threats:
  - {center_km: [12, 40], radius_km: 6, grade: 2.5, appears_at_s: 30}
  - {center_km: [40, 40], radius_km: 6, grade: 2, appears_at_s: 30}
uavs:
  - {id: UAV-1, start_km: [6, 20], target_km: [10, 68], speed_mps: [200, 300]}
  - {id: UAV-2, start_km: [24, 20], target_km: [40, 60], speed_mps: [200, 300]}
  - {id: UAV-3, start_km: [40, 20], target_km: [50, 68], speed_mps: [200, 300]}
# The paper's parameters (section 4). heuristic: cost-to-go is uavplan's default; set
# heuristic: paper for Eq. 9 exactly as the paper writes it.
planner: {algorithm: aco, heuristic: cost-to-go, ants: 20, iterations: 20, alpha: 3, beta: 2,
          rho: 0.7, q: 10, tau_min: 0.1, tau_max: 10, candidates: 4, max_turn_deg: 45, seed: 1}
simulation: {dt_s: 1.0, sensor_range_km: 5}
