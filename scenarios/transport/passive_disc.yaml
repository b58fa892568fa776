# A disc thrown sliding and spinning across the floor, no robot holding it: the floor friction
# on its own. Uniform Coulomb friction over a uniform disc stops its sliding and its spinning at
# the same instant, ending with v / (R w) = 0.653 (Farkas et al., Phys. Rev. Lett. 90, 248302,
# 2003); tests/test_friction.py checks it.
name: passive-disc
description: >
  A 10 kg disc of 0.45 m radius starts at 1 m/s and 4 rad/s on a floor with mu 0.3 and slides
  to rest in about 0.6 s; no robots.
duration: 1.0
metrics: {settle_time: 0.5}
payload:
  shape: {kind: circle, radius: 0.45}
  mass: 10.0
  initial_velocity: [1.0, 0.0, 4.0]
  friction: {mu: 0.3}
plan: {kind: hold, pose: [0.0, 0.0, 0.0]}   # the start pose (nothing follows it)
robots: []
