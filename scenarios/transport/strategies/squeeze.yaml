# The strategy comparison task (../beam_tow.yaml), strategy: squeeze.
extends: ../beam_tow.yaml
name: strategy-squeeze
description: >
  A 1.6 m, 12 kg beam on a floor with friction (mu 0.1), held at its ends by two WMMs, carried
  2.55 m along x at 0.3 m/s (1 s smooth start, the robots tow it from the -y side). equal_share
  plus a 20 N grip (internal force), ramped over 2 s.
set:
  robots.*.strategy: {kind: squeeze, internal_force: 20.0, ramp: 2.0}
