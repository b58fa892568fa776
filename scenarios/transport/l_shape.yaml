# Three robots carry an L-shaped payload (two convex pieces on one body) along a line.
name: l-shape
description: >
  A 12 kg L (a 1.6 m bar with a 0.8 m leg at its right end), its centre of mass where the
  pieces' areas put it, on a floor with friction (mu 0.2) uniform over the L; held at both
  ends of the bar and at the tip of the leg, carried 2.78 m along x at 0.3 m/s by equal_share.
  The friction acts at the L's area centroid, off the anchors' centroid, so the three robots
  share the load unequally.
duration: 10.0
metrics: {settle_time: 3.0}
payload:
  shape:
    kind: compound
    pieces:
      - [[-0.8, -0.1], [0.8, -0.1], [0.8, 0.1], [-0.8, 0.1]]
      - [[0.6, 0.1], [0.8, 0.1], [0.8, 0.9], [0.6, 0.9]]
  mass: 12.0
  friction: {mu: 0.2}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.5}
robots:
  - name: left
    slot: [-0.9, -0.55, 0.0]
    anchor: [-0.7, 0.0]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: right
    slot: [0.5, -0.55, 0.0]
    anchor: [0.7, 0.0]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
  - name: leg
    slot: [0.2, 1.25, 0.0]
    anchor: [0.7, 0.8]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
