# One open-loop trial under a 2 N force limit, for the console's contradiction test:
# on the simulated rig the sleeve's drag passes 2 N during the pull, so the trial
# ends in a real force stop (no stop injected), and "success" contradicts the data.
format: trialrunner.protocol/1

study:
  id: console-low-limit
  title: Console test (one trial, 2 N force limit)
  version: 1.0.0
  approval: "not for participants: console tests only"
  consent_form_version: "1"

safety:
  force_limit_n: 2

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

blocks:
  - id: trials
    kind: trial
    methods: [open_loop]
    start_heights_cm: [5]
    garment: gown
