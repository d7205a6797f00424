# The paper's three belt-speed regimes in one run (zeta = 0.01, alpha = 3, n = 1):
#   V = 0.1  two spiral sources: stick-slip orbit around the right spiral
#   V = 0.33 left source, right sink: stick-slip outside the right sink's unstable cycle
#   V = 0.5  two sinks, each inside an unstable slip cycle: stick-slip outside them
# then a reset (back to z = 3.2 at V = 0.1, segment 1) and a heavier normal load.
#   run_scenario config/scenarios/paper_regimes.yaml --out bags/paper_regimes
#   sim_node --ros-args -p scenario:=config/scenarios/paper_regimes.yaml -p exit_at_end:=true
name: paper_regimes
description: the paper's three belt-speed regimes, a reset, then n = 1.5
parameters: {belt_speed: 0.1, normal_load: 1.0, zeta: 0.01, alpha: 3.0}
initial: {z: 3.2, z_dot: 0.0}
duration: 150.0
actions:
  - {t: 50.0, belt_speed: 0.33}
  - {t: 100.0, belt_speed: 0.5}
  - {t: 120.0, reset: true}
  - {t: 130.0, normal_load: 1.5}
