# yaml-language-server: $schema=../docs/protocol.schema.json
# A short session for quick checks of the whole chain (dry runs, CI, a rig shake-down):
# one practice trial, four recorded trials, one short tilt demo and a one-place
# calibration sweep. The paper's parameters throughout; not a study.
format: trialrunner.protocol/1

study:
  id: smoke
  title: Smoke test (short session, paper parameters)
  version: 1.0.0
  approval: "not for participants: rig checks and dry runs only"
  consent_form_version: "1"

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

blocks:
  - id: practice
    kind: practice
    methods: [open_loop]
    start_heights_cm: [5]
    garment: gown

  - id: trials
    kind: trial
    methods: [open_loop, capacitive]
    start_heights_cm: [5, 15]
    garment: gown
    order: {mode: alternate, even_leads: capacitive}

  - id: tilt
    kind: demo
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    condition: tilt
    motion: {profile: random_tilt, amplitude_cm: 10, max_speed_cm_s: 5}

  - id: calibration
    kind: calibration
    locations_cm: [20]
