# Another study: three methods, one of them a second capacitive controller with other
# gains (a method-level controller override), counterbalanced across participants by a
# balanced Latin square over the methods.
format: trialrunner.protocol/1
study:
  id: three-methods
  title: Two capacitive controllers against open loop
  version: 1.0.0
  approval: TEST-0002
  consent_form_version: "1"
methods:
  open_loop: {law: fixed_height}
  capacitive: {law: capacitive_pd}
  capacitive_soft:
    law: capacitive_pd
    description: lower gains, slower approach
    controller: {kp: 0.15, kd: 0.05, d_desired_cm: 6}
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
blocks:
  - id: methods
    kind: trial
    methods: [open_loop, capacitive, capacitive_soft]
    start_heights_cm: [5, 10]
    repetitions: 3
    garment: gown
    order: {mode: counterbalanced, factor: method}
