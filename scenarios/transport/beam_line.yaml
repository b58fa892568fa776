# Two robots carry a beam along a straight line, each holding one end.
name: beam-line
description: >
  A 1.6 m, 10 kg beam held at its ends by two WMMs standing on the same side, carried 3.45 m
  along x at 0.3 m/s (1 s smooth start). Both share the load equally (equal_share).
duration: 12.0
time:
  physics_dt: 0.001
  control_period: 0.001
payload:
  shape: {kind: box, size: [1.6, 0.2]}
  mass: 10.0
  friction: {mu: 0.0}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.0}
robots:
  - name: left
    slot: [-0.9, -0.55, 0.0]
    anchor: [-0.7, 0.0]
    strategy: {kind: equal_share}
    controller:
      gains: {kv: 20, kp: 100, kf: 0.2}
  - name: right
    slot: [0.5, -0.55, 0.0]
    anchor: [0.7, 0.0]
    strategy: {kind: equal_share}
    controller:
      gains: {kv: 20, kp: 100, kf: 0.2}
