# The paper's third test (Fig. 8): an unmeasured sinusoidal force on the end-effector.
name: paper-test3
description: >
  End-effector line x = t m, y = 0.25 m; base axle midpoint x = t, y = 0; an unmeasured
  disturbance F_y = 10 sin(4 x_EE) N at the end-effector. Gains of Table 3, row Fig. 8.
duration: 10.0
time:
  physics_dt: 0.001
  control_period: 0.001
robots:
  - name: wmm
    controller:
      gains: {kv: 40, kp: 400, kf: 10, k2: 5, xi: 2, kpv: 4, kpw: 8, k5: 0, k6: 0}
    task:
      ee: {kind: line, start: [0.0, 0.25], velocity: [1.0, 0.0]}
      base: {kind: line, start: [0.0, 0.0], velocity: [1.0, 0.0]}
    disturbances:
      - {kind: position_sine, amplitude: [0.0, 10.0], wavenumber: 4.0, axis: x}
