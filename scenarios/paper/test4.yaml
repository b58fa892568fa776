# The paper's fourth test (Fig. 9): a compliant wall in the way of the end-effector.
name: paper-test4
description: >
  Base axle midpoint x = t, y = 0; end-effector y = 0.25 sin(x) m; a wall at y = 0.125 m
  (stiffness 1000 N/m, force measured by the wrist sensor), desired force 0.
  Gains of Table 3, row Fig. 9.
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
      force: [0.0, 0.0]
environment:
  walls:
    - {name: wall, point: [0.0, 0.125], normal: [0.0, -1.0], stiffness: 1000.0, measured: true}
