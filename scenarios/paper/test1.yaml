# The paper's first test (Fig. 6): end-effector on a sine, base axle midpoint on a line.
name: paper-test1
description: >
  End-effector y = 0.25 sin(x) m with x = t m; base axle midpoint along y = 0, x = t.
  Gains of Table 3, row Fig. 6.
duration: 10.0
time:
  physics_dt: 0.001
  control_period: 0.001
robots:
  - name: wmm
    controller:
      gains: {kv: 10, kp: 25, kf: 10, k2: 5, xi: 2, kpv: 4, kpw: 8, k5: 0, k6: 0}
    task:
      ee: {kind: sine, start: [0.0, 0.0], speed: 1.0, amplitude: 0.25, wavenumber: 1.0}
      base: {kind: line, start: [0.0, 0.0], velocity: [1.0, 0.0]}
