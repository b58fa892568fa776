# The strategy comparison task (../beam_tow.yaml), strategy: equal_share.
extends: ../beam_tow.yaml
name: strategy-equal_share
description: >
  A 1.6 m, 12 kg beam on a floor with friction (mu 0.1), held at its ends by two WMMs, carried
  2.55 m along x at 0.3 m/s (1 s smooth start, the robots tow it from the -y side). Both feed
  forward half the planned wrench, with force feedback (kf 0.2).
set:
  robots.*.strategy: {kind: equal_share}
