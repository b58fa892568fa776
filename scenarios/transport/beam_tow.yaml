# Two robots tow a beam on a rough floor: the task of the strategy comparison (every file of
# strategies/ extends this one and changes only the strategy). Add a grasp error with
#   --set robots.rear.anchor=[-0.71,0.0] --set robots.rear.anchor_belief=[-0.70,0.0]
name: beam-tow
description: >
  A 1.6 m, 12 kg beam on a floor with friction (mu 0.1), held at its ends by two WMMs, carried
  2.55 m along x at 0.3 m/s (1 s smooth start, the robots tow it from the -y side).
duration: 9.0
metrics: {settle_time: 2.0}
payload:
  shape: {kind: box, size: [1.6, 0.2]}
  mass: 12.0
  friction: {mu: 0.1}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.0}
robots:
  - name: rear
    slot: [-0.9, -0.55, 0.0]
    anchor: [-0.7, 0.0]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: front
    slot: [0.5, -0.55, 0.0]
    anchor: [0.7, 0.0]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
