# The strategy comparison task (../beam_tow.yaml), strategy: leader_follower.
extends: ../beam_tow.yaml
name: strategy-leader_follower
description: >
  A 1.6 m, 12 kg beam on a floor with friction (mu 0.1), held at its ends by two WMMs, carried
  2.55 m along x at 0.3 m/s (1 s smooth start, the robots tow it from the -y side). The front
  robot follows the plan; the rear one knows no plan and yields to what it feels (admittance 2
  kg, 2 N s/m).
set:
  robots.rear.strategy: {kind: leader_follower, role: follower, mass: 2.0, damping: 2.0}
  robots.front.strategy: {kind: leader_follower, role: leader}
