# A mixed team: two WMMs and one omnidirectional robot (kind: omni, docs/robot-kinds.md) carry
# one box. Every robot sees the end-effector interface only, so any strategy runs the team:
#   --set robots.*.strategy='{kind: leader_follower}'
name: mixed-team
description: >
  A 1.6 m x 0.4 m, 12 kg box on a floor with friction (mu 0.1), held by two WMMs at the rear
  and front of its -y side and by one omnidirectional (Mecanum) robot at the middle of its +y
  side, carried 1.65 m along x at 0.3 m/s (1 s smooth start). equal_share for every robot; the
  omni robot's slot is the pose of its base's centre, a WMM's that of its axle midpoint.
duration: 6.0
metrics: {settle_time: 2.0}
payload:
  shape: {kind: box, size: [1.6, 0.4]}
  mass: 12.0
  friction: {mu: 0.1}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.0}
robots:
  - name: rear
    slot: [-0.9, -0.75, 0.0]
    anchor: [-0.7, -0.2]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: front
    slot: [0.5, -0.75, 0.0]
    anchor: [0.7, -0.2]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: omni
    kind: omni
    slot: [-0.1, 0.75, 0.0]
    anchor: [0.0, 0.2]
    initial: {elbow: negative}
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
