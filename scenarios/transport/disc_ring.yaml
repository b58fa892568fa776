# Five robots evenly around a disc carry it along a straight line; no slot is written by hand.
name: disc-ring
description: >
  A 1.2 m, 15 kg disc on a floor with friction (mu 0.1), held by five WMMs at evenly spaced
  anchors 0.1 m inside its rim (a ring formation), each base placed automatically facing the
  direction of travel; carried 2.85 m along x at 0.3 m/s (1 s smooth start). equal_share for
  every robot.
duration: 10.0
metrics: {settle_time: 2.0}
payload:
  shape: {kind: circle, radius: 0.6}
  mass: 15.0
  friction: {mu: 0.1}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.0}
robots:
  - formation: {kind: ring, count: 5, offset: 0.1}
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
