# A slow belt-speed ramp up, back down and up again, starting at rest on the right sink at V = 0.5
# (z = 3.1316174951209774, the right equilibrium there): the hysteresis between the sinks and the
# stick-slip orbit. Going down, the slider stays on the sink (it moves with the equilibrium, inside
# its unstable slip cycle) until the right spiral turns unstable at its Hopf point (V = 0.3155):
# then it spirals out onto the stick-slip orbit. Going back up it stays on the orbit, which coexists
# with the sinks up to V = 0.6 and beyond: at V = 0.4, 0.5 and 0.6 the two passes end on different
# attractors. Each speed is held 60 s.
#   run_scenario config/scenarios/belt_speed_hysteresis.yaml --out bags/hysteresis && analyze_bag bags/hysteresis
name: belt_speed_hysteresis
description: V from 0.5 up to 0.6, down to 0.1 and back up to 0.6 in steps of 0.05 held 60 s
parameters: {belt_speed: 0.5, normal_load: 1.0, zeta: 0.01, alpha: 3.0}
initial: {z: 3.1316174951209774, z_dot: 0.0}
duration: 1380.0
actions:
  - {t: 60.0, belt_speed: 0.55}
  - {t: 120.0, belt_speed: 0.6}
  - {t: 180.0, belt_speed: 0.55}
  - {t: 240.0, belt_speed: 0.5}
  - {t: 300.0, belt_speed: 0.45}
  - {t: 360.0, belt_speed: 0.4}
  - {t: 420.0, belt_speed: 0.35}
  - {t: 480.0, belt_speed: 0.3}
  - {t: 540.0, belt_speed: 0.25}
  - {t: 600.0, belt_speed: 0.2}
  - {t: 660.0, belt_speed: 0.15}
  - {t: 720.0, belt_speed: 0.1}
  - {t: 780.0, belt_speed: 0.15}
  - {t: 840.0, belt_speed: 0.2}
  - {t: 900.0, belt_speed: 0.25}
  - {t: 960.0, belt_speed: 0.3}
  - {t: 1020.0, belt_speed: 0.35}
  - {t: 1080.0, belt_speed: 0.4}
  - {t: 1140.0, belt_speed: 0.45}
  - {t: 1200.0, belt_speed: 0.5}
  - {t: 1260.0, belt_speed: 0.55}
  - {t: 1320.0, belt_speed: 0.6}
