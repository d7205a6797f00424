# scripts/demo.py --quick (the test of the demo): demo_regimes.yaml with shorter segments.
name: demo_regimes_quick
description: demo_regimes with shorter segments
parameters: {belt_speed: 0.5, normal_load: 1.0, zeta: 0.01, alpha: 3.0, sample_rate: 100.0}
initial: {z: 3.2008576071774577, z_dot: 0.0}
duration: 225.0
actions:
  - {t: 150.0, belt_speed: 0.1}
  - {t: 175.0, belt_speed: 0.33}
  - {t: 200.0, belt_speed: 0.5}
