# Three robots around a triangular payload carry it along an arc (the paper's Fig. 1).
name: triangle-arc
description: >
  A 15 kg equilateral triangle (1.2 m sides) on a floor with friction (mu 0.2), held near its
  three corners by three WMMs, carried on a 3 m radius arc at 0.3 m/s, turning with it. Every
  robot feeds forward its part of the minimum-norm wrench distribution (equal_share).
duration: 15.0
metrics: {settle_time: 3.0}
payload:
  shape: {kind: polygon, vertices: [[0.7, 0.0], [-0.35, 0.606], [-0.35, -0.606]]}
  mass: 15.0
  friction: {mu: 0.2}
plan:
  kind: arc
  center: [0.0, 3.0]
  radius: 3.0
  start_angle: -1.5707963267948966
  angular_speed: 0.1
  heading: 0.0
  rotate: true
  ramp: 1.5
robots:
  - name: front
    slot: [0.864, 0.0, 0.0]
    anchor: [0.63, 0.0]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: left
    slot: [-0.531, 0.995, 0.0]
    anchor: [-0.315, 0.545]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: right
    slot: [-0.531, -0.995, 0.0]
    anchor: [-0.315, -0.545]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
