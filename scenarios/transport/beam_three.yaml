# Three robots along a beam carry it along a straight line; no slot is written by hand.
name: beam-three
description: >
  A 2.4 m, 15 kg beam on a floor with friction (mu 0.1), held by three WMMs at its ends and
  its middle (an along formation on its axis, 0.1 m inside each end), each base placed
  automatically facing the direction of travel; carried 2.85 m along x at 0.3 m/s (1 s smooth
  start). equal_share for every robot.
duration: 10.0
metrics: {settle_time: 2.0}
payload:
  shape: {kind: box, size: [2.4, 0.2]}
  mass: 15.0
  friction: {mu: 0.1}
plan: {kind: line, start: [0.0, 0.0, 0.0], velocity: [0.3, 0.0], ramp: 1.0}
robots:
  - formation: {kind: along, count: 3, offset: 0.1}
    names: [rear, middle, front]
    strategy: {kind: equal_share}
    controller: {gains: {kv: 20, kp: 100, kf: 0.2}}
