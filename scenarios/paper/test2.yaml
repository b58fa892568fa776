# The paper's second test (Fig. 7): a base path that the arm cannot reach from the
# end-effector path. The end-effector keeps priority; the base gives way.
name: paper-test2
description: >
  End-effector y = 0.25 sin(x) m with x = t m; base axle midpoint on a line drifting sideways,
  x = t, y = -0.2 t m, which the arm cannot reach from the end-effector path after about 4 s.
  Gains of Table 3, row Fig. 7.
duration: 10.0
time:
  physics_dt: 0.001
  control_period: 0.001
robots:
  - name: wmm
    controller:
      gains: {kv: 40, kp: 400, kf: 10, k2: 5, xi: 2, kpv: 4, kpw: 8, k5: 0, k6: 0}
    task:
      ee: {kind: sine, start: [0.0, 0.0], speed: 1.0, amplitude: 0.25, wavenumber: 1.0}
      base: {kind: line, start: [0.0, 0.0], velocity: [1.0, -0.2]}
