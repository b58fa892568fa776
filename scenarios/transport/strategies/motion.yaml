# The strategy comparison task (../beam_tow.yaml), strategy: motion.
extends: ../beam_tow.yaml
name: strategy-motion
description: >
  A 1.6 m, 12 kg beam on a floor with friction (mu 0.1), held at its ends by two WMMs, carried
  2.55 m along x at 0.3 m/s (1 s smooth start, the robots tow it from the -y side). Both robots
  track their anchors by impedance control, no force term.
set:
  robots.*.strategy: {kind: motion}
