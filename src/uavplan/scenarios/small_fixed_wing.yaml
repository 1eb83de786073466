# The paper's main experiment (Duan et al. 2009, section 4) scaled to a small fixed-wing
# class: every position and radius x 0.1 (a 6 x 7 km region on a 0.1 km mesh), speeds
# 18-30 m/s and a bank limit of 30 degrees (turn radius 0.159 km at 30 m/s, 0.057 km at
# 18 m/s). Times are the paper's: distances and speeds both scale by 0.1, and so does the
# separation the UAVs keep (0.1 km).
name: small-fixed-wing
description: >
  Three small fixed-wing UAVs (18-30 m/s, at most 30 degrees of bank) cross a 6 x 7 km
  area with five known threats to three targets; two pop-up threats appear in flight and
  force replanning. The paper's geometry at a tenth of its size.
region: {width_km: 6, height_km: 7, spacing_km: 0.1}
cost: {threat_weight: 0.75}
threats:
  - {center_km: [5.2, 3.2], radius_km: 1.0, grade: 2}
  - {center_km: [3.6, 2.6], radius_km: 0.6, grade: 1.2}
  - {center_km: [2.2, 4.8], radius_km: 0.8, grade: 1.6}
  - {center_km: [2.6, 5.6], radius_km: 1.2, grade: 1.4}
  - {center_km: [3.0, 3.0], radius_km: 0.9, grade: 2}
popup_threats:
  - {center_km: [1.2, 4.0], radius_km: 0.6, grade: 2.5, appears_at_s: 30}
  - {center_km: [4.0, 4.0], radius_km: 0.6, grade: 2, appears_at_s: 30}
uavs:
  - {id: UAV-1, start_km: [0.6, 2.0], target_km: [1.0, 6.8], speed_mps: [18, 30],
     max_bank_deg: 30}
  - {id: UAV-2, start_km: [2.4, 2.0], target_km: [4.0, 6.0], speed_mps: [18, 30],
     max_bank_deg: 30}
  - {id: UAV-3, start_km: [4.0, 2.0], target_km: [5.0, 6.8], speed_mps: [18, 30],
     max_bank_deg: 30}
planner: {algorithm: aco, heuristic: cost-to-go, ants: 20, iterations: 20, alpha: 3, beta: 2,
          rho: 0.7, q: 10, tau_min: 0.1, tau_max: 10, candidates: 4, max_turn_deg: 45, seed: 1,
          separation_km: 0.1}
simulation: {dt_s: 1.0, sensor_range_km: 0.5}
