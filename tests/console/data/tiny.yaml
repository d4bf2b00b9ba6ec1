# A three-trial protocol for the console's end-to-end tests: short and fast on the
# simulated rig (paper parameters otherwise).
format: trialrunner.protocol/1

study:
  id: console-tiny
  title: Console end-to-end test (three trials)
  version: 1.0.0
  approval: "not for participants: console tests only"
  consent_form_version: "1"

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

blocks:
  - id: trials
    kind: trial
    instructions: >
      Arm straight, pointed forward, parallel to the floor; fingers in a fist.
    methods: [open_loop, capacitive]
    start_heights_cm: [5]
    garment: gown
    order: {mode: alternate, even_leads: capacitive}
  - id: high
    kind: trial
    methods: [capacitive]
    start_heights_cm: [15]
    garment: gown
