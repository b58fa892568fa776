# Two robots side by side, each on its own task: one end-effector on a line, one on a sine.
# A small scene for the viewer and its tests.
name: two-robots
duration: 4.0
metrics: {settle_time: 1.0}
robots:
  - name: r1
    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}
    task:
      ee: {kind: line, start: [0.5, 0.3], velocity: [0.4, 0.0]}
      base: {kind: line, start: [0.0, 0.0], velocity: [0.4, 0.0]}
  - name: r2
    controller: {gains: {kv: 10, kp: 25, kf: 0, k2: 5, xi: 2, kpv: 4, kpw: 8}}
    task:
      ee: {kind: sine, start: [0.4, 1.5], speed: 0.4, amplitude: 0.2}
      base: {kind: line, start: [0.0, 1.5], velocity: [0.4, 0.0]}
