# A normal-load ramp down to detachment and back, at V = 0.1 from the stick-slip orbit: n from 1
# down to 0 and back to 1, each value held 30 s. Below the load at which the contact force R can
# vanish the slider leaves the belt (DETACHMENT events, phase DETACHED, no friction) and lands again
# (CONTACT_REGAINED); with the load back at n = 1 it returns to the stick-slip orbit.
#   run_scenario config/scenarios/normal_load_detachment.yaml --out bags/detachment && analyze_bag bags/detachment
name: normal_load_detachment
description: n from 1 down to 0 and back to 1 at V = 0.1, each value held 30 s
parameters: {belt_speed: 0.1, normal_load: 1.0, zeta: 0.01, alpha: 3.0}
initial: {z: 3.2, z_dot: 0.0}
duration: 510.0
actions:
  - {t: 30.0, normal_load: 0.8}
  - {t: 60.0, normal_load: 0.6}
  - {t: 90.0, normal_load: 0.4}
  - {t: 120.0, normal_load: 0.3}
  - {t: 150.0, normal_load: 0.2}
  - {t: 180.0, normal_load: 0.1}
  - {t: 210.0, normal_load: 0.05}
  - {t: 240.0, normal_load: 0.0}
  - {t: 270.0, normal_load: 0.05}
  - {t: 300.0, normal_load: 0.1}
  - {t: 330.0, normal_load: 0.2}
  - {t: 360.0, normal_load: 0.3}
  - {t: 390.0, normal_load: 0.4}
  - {t: 420.0, normal_load: 0.6}
  - {t: 450.0, normal_load: 0.8}
  - {t: 480.0, normal_load: 1.0}
