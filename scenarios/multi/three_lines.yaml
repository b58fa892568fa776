# Three robots side by side, each on its own line: the paper's first test three times over,
# with different sine amplitudes and phases. No payload: the robots do not interact, so it
# measures the distributed runtime (one controller process per robot) and checks that
# lockstep records exactly what inprocess records.
name: three-lines
description: >
  Base axle midpoints along y = -2, 0, 2 m at 1 m/s; each end-effector on a sine about its
  robot's line. Gains of Table 3, row Fig. 6.
duration: 10.0
time:
  physics_dt: 0.001
  control_period: 0.001
robots:
  - name: r1
    controller:
      gains: {kv: 10, kp: 25, kf: 10, k2: 5, xi: 2, kpv: 4, kpw: 8, k5: 0, k6: 0}
    task:
      ee: {kind: sine, start: [0.0, -2.0], speed: 1.0, amplitude: 0.25, wavenumber: 1.0}
      base: {kind: line, start: [0.0, -2.0], velocity: [1.0, 0.0]}
  - name: r2
    controller:
      gains: {kv: 10, kp: 25, kf: 10, k2: 5, xi: 2, kpv: 4, kpw: 8, k5: 0, k6: 0}
    task:
      ee: {kind: sine, start: [0.0, 0.0], speed: 1.0, amplitude: 0.2, wavenumber: 1.5}
      base: {kind: line, start: [0.0, 0.0], velocity: [1.0, 0.0]}
  - name: r3
    controller:
      gains: {kv: 10, kp: 25, kf: 10, k2: 5, xi: 2, kpv: 4, kpw: 8, k5: 0, k6: 0}
    task:
      ee: {kind: sine, start: [0.0, 2.0], speed: 1.0, amplitude: 0.15, wavenumber: 2.0,
           phase: 0.5}
      base: {kind: line, start: [0.0, 2.0], velocity: [1.0, 0.0]}
