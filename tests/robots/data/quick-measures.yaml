# quick.yaml with a rating after the trial (format /2): a robot-in-the-loop rehearsal
# asks the simulated participant its protocol's measures too. Not a study.
format: trialrunner.protocol/2
study:
  id: quick-measures
  title: One fast trial (robot-in-the-loop tests)
  version: 1.0.0
  approval: "not for participants: tests only"
  consent_form_version: "1"
sensor_model:
  alpha_cm: 84.38
  beta_counts: 4.681
  delta_c_floor_counts: -3.5
  contact_distance_cm: 0.5
  range_cm: 10
  baseline_samples: 20
controller:
  rate_hz: 10
  step_along_arm_cm: 2
  kp: 0.3
  kd: 0.2
  d_desired_cm: 5
  settling_s: 0.5
methods:
  capacitive:
    law: capacitive_pd
garments:
  gown:
    sleeve_length_cm: 25
    opening_width_cm: 20
measures:
  comfort:
    type: likert
    prompt: How comfortable was it?
    points: 5
    anchors: [{point: 1, label: not at all}, {point: 5, label: very}]

blocks:
  - id: trials
    kind: trial
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    after_trial: [comfort]
