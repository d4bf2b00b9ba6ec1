# yaml-language-server: $schema=../docs/sweep.schema.json
# A design question answered by simulation (docs/sweeps.md walks through it): does a
# long-sleeve shirt under the gown change how well capacitive control tracks a moving
# arm, and how many participants would a study need to show it? Each replicate is one
# simulated study of 8 people; every study of its first 4 and of all 8 is analysed alone
# (GEE, participant-clustered), and power is the share of studies that detect the
# difference. The participants make sudden arm movements at 3 per minute (about the
# paper's contact count; off by default, docs/validation.md says why); add levels to
# the axis to ask how the answer depends on them.
#   trialrunner sweep sweeps/shirt-power.yaml --out runs/shirt-power
format: trialrunner.sweep/1
id: shirt-power
title: Long-sleeve shirt vs none, tracking error in the tilt demo (power by simulation)
protocol: protocols/tilt-demos.yaml
rig: ../rigs/sim.yaml
participants: 8
replicates: 20
seed: 0
record: none
axes:
  - sim.behaviour.sudden_rate_per_min: [3]
power:
  outcome: tracking_error_mean_cm
  between: condition
  levels: [tilt, long-sleeve]
  where: {kind: demo}
  participants: [4, 8]
  test: gee
