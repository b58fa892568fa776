# The worked example of docs/studies.md: how two force-sharing strategies cope with a grasp
# error (the rear robot believes its anchor is off by grasp_error along the beam), over seeds
# of wrist-sensor noise and a payload mass drawn per seed.
name: grasp
scenarios: [../../scenarios/transport/strategies/equal_share.yaml]
set:
  - duration=6
  - metrics.settle_time=3
  - robots.rear.anchor_belief=[-0.7, 0.0]          # the true anchor, moved by grasp_error
  - "robots.*.sensors=[{kind: wrist_noise, std: [0.5, 0.5], bandwidth: 100}]"
grid:
  robots.*.strategy.kind: [equal_share, motion]
  grasp_error: {path: robots.rear.anchor_belief.0, relative: true,
                values: [0.0, 0.0025, 0.005, 0.01, 0.02]}
random:
  payload.mass: {normal: {mean: 12.0, std: 1.0}}
seeds: 3
metrics: [internal_force_rms, max(robots.*.force_error_rms), robots.rear.load_share_mean,
          payload.position_error_max]
