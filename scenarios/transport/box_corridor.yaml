# Four robots move a box along waypoints through a corridor between obstacles.
name: box-corridor
description: >
  A 20 kg, 1.2 m x 0.8 m box on a floor with friction (mu 0.15), held at its four corners by
  four WMMs, moved along a smooth S-shaped path through waypoints (0.3 m/s, 0.2 rad/s at most)
  between pillars and a wall segment. equal_share for every robot.
duration: 30.0
metrics: {settle_time: 3.0}
payload:
  shape: {kind: box, size: [1.2, 0.8]}
  mass: 20.0
  friction: {mu: 0.15}
plan:
  kind: waypoints
  poses: [[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [4.0, 0.8, 0.3], [6.0, 1.2, 0.0]]
  max_speed: 0.3
  max_turn_rate: 0.2
environment:
  obstacles:
    - {kind: box, name: pillar_south, center: [3.0, -1.9], size: [0.6, 0.6]}
    - {kind: box, name: pillar_north, center: [2.2, 2.0], size: [0.6, 0.6]}
    - {kind: segment, name: wall_east, a: [4.6, -0.9], b: [7.0, -0.6], radius: 0.05}
robots:
  - name: front_left
    slot: [0.284, 0.8, 0.0]
    anchor: [0.5, 0.35]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: front_right
    slot: [0.284, -0.8, 0.0]
    anchor: [0.5, -0.35]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: rear_left
    slot: [-0.716, 0.8, 0.0]
    anchor: [-0.5, 0.35]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: rear_right
    slot: [-0.716, -0.8, 0.0]
    anchor: [-0.5, -0.35]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
