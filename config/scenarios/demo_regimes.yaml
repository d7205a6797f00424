# make demo (scripts/demo.py): the live demo's run. It starts at V = 0.5 inside the unstable
# slip cycle around the right sink (z0 = z_eq + 0.2 * (cycle z_max - z_eq) = 3.2008576071774577,
# from core.orbits.find_slip_cycle), where the motion decays to the sink, then switches the belt
# speed through the paper's three regimes; each regime ends on the stick-slip orbit.
name: demo_regimes
description: a decay to the right sink at V = 0.5, then stick-slip at V = 0.1, 0.33 and 0.5
parameters: {belt_speed: 0.5, normal_load: 1.0, zeta: 0.01, alpha: 3.0, sample_rate: 100.0}
initial: {z: 3.2008576071774577, z_dot: 0.0}
duration: 290.0
actions:
  - {t: 170.0, belt_speed: 0.1}
  - {t: 210.0, belt_speed: 0.33}
  - {t: 250.0, belt_speed: 0.5}
