# Another study: the LEFT arm, three other start heights, alternating methods in the
# listed order for everyone (no parity rule), two repetitions.
format: trialrunner.protocol/1
study:
  id: left-arm-heights
  title: Left-arm dressing from three heights
  version: 0.1.0
  approval: TEST-0001
  consent_form_version: "2b"
  arm: left
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
blocks:
  - id: heights
    kind: trial
    methods: [open_loop, capacitive]
    start_heights_cm: [3, 8, 12]
    repetitions: 2
    garment: gown
    order: {mode: alternate}
