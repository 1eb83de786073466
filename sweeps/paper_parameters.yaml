# The paper's three-UAV scenario (Duan et al. 2009, section 4) over a grid of the colony
# parameters the paper fixes (ants, iterations, evaporation rho), pre-planning only, with
# the paper's own heuristic (Eq. 9); uavplan's default cost-to-go heuristic finds the exact
# optimum here with almost any setting.
#   uavplan sweep sweeps/paper_parameters.yaml --out paper_parameters.parquet
#   uavplan sweep-report paper_parameters.parquet --out paper_parameters-report
name: paper-parameters
description: Pre-plans of the paper's scenario over ants x iterations x rho, five seeds each.
scenario: paper_three_uav        # a built-in name, or a scenario file relative to this file
run: plan
grid:
  heuristic: paper               # one value fixes a field
  ants: [5, 10, 20, 40]
  iterations: [5, 10, 20]
  rho: [0.3, 0.5, 0.7, 0.9]
seeds: 5
