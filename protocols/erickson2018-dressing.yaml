# yaml-language-server: $schema=../docs/protocol.schema.json
# The study of Erickson, Collier, Kapusta & Kemp (2018), "Tracking Human Pose During
# Robot-Assisted Dressing using Single-Axis Capacitive Proximity Sensing".
# One session per participant: 4 practice trials, 40 recorded pose-error trials,
# three arm-motion demos and the calibration sweep.
format: trialrunner.protocol/1

study:
  id: erickson2018-dressing
  title: Robot-assisted dressing with single-axis capacitive sensing
  version: 1.0.0
  approval: "IRB protocol (reference held by the lab)"
  consent_form_version: "1"
  arm: right
  description: >
    A PR2 pulls the sleeve of a hospital gown (and, in a demo, a cardigan) onto the
    participant's right arm, from four starting heights above the fist, with and
    without capacitive feedback.

sensor_model:          # d = alpha / (ΔC + beta), fitted on the study's tool
  alpha_cm: 84.38
  beta_counts: 4.681
  delta_c_floor_counts: -3.5
  contact_distance_cm: 0.5      # ΔC ≥ 165 with this model
  range_cm: 10
  baseline_samples: 50

controller:
  rate_hz: 10
  step_along_arm_cm: 0.5
  kp: 0.3
  kd: 0.2
  d_desired_cm: 5
  settling_s: 1.5

safety:
  force_limit_n: 10
  stale_ft_s: 0.1
  stale_capacitance_s: 0.25
  max_z_step_cm: 2
  workspace: {x_min_cm: -5, x_max_cm: 95, y_abs_max_cm: 10, z_min_cm: -30, z_max_cm: 30}

methods:
  open_loop:
    law: fixed_height
    description: straight line along the arm, z fixed
  capacitive:
    law: capacitive_pd
    description: PD control of z on the capacitive distance estimate

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20
  cardigan:
    description: knitted cardigan, long narrow sleeve
    sleeve_length_cm: 55
    opening_width_cm: 12

clothing:
  long_sleeve_shirt:
    description: long-sleeve cotton shirt worn under the gown
    thickness_cm: 0.2

outcome_question:
  prompt: Are the arm and shoulder both in the sleeve?
  answers:
    - {key: s, outcome: success, label: "yes: arm and shoulder in the sleeve", success: true}
    - {key: c, outcome: caught, label: "no: the fist caught on the sleeve"}
    - {key: m, outcome: missed, label: "no: the sleeve missed the arm"}

# A caught or missed sleeve is a result, not a failed trial: only attempts that did
# not run to the end are repeated. Every attempt is kept in the record.
repeat:
  when: [aborted, fault, interrupted]
  max_attempts: 3

blocks:
  # Start heights are above the top of the fist: 5, 10, 15, 20 cm are 0, 5, 10 and
  # 15 cm of pose error for a plate that should stay 5 cm above the arm.
  - id: practice
    kind: practice
    title: Practice (open loop, each height)
    instructions: >
      Arm straight, pointed forward, parallel to the floor; fingers in a fist,
      knuckles vertical. Hold the fist at the marked height.
    methods: [open_loop]
    start_heights_cm: [5, 10, 15, 20]
    garment: gown

  - id: pose-error
    kind: trial
    title: Pose error (4 heights × 2 methods × 5)
    instructions: >
      Arm straight, pointed forward, parallel to the floor; fingers in a fist,
      knuckles vertical. Hold the fist at the marked height and keep still.
    methods: [open_loop, capacitive]
    start_heights_cm: [5, 10, 15, 20]
    repetitions: 5
    garment: gown
    # Heights in ascending blocks; methods alternate within each height, and an
    # even participant number starts each height with the capacitive method.
    order: {mode: alternate, even_leads: capacitive}

  - id: tilt-gown
    kind: demo
    title: Arm motion, gown
    instructions: >
      Start with the arm level. During the trial, tilt the arm up and down at any
      time, keeping the hand within 20 cm above or below the start.
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    condition: tilt
    motion: {profile: random_tilt, amplitude_cm: 20, max_speed_cm_s: 5}

  - id: tilt-shirt
    kind: demo
    title: Arm motion, long-sleeve shirt under the gown
    instructions: >
      The participant wears the long-sleeve cotton shirt. Tilt the arm as before,
      the hand within 20 cm above or below the start.
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    clothing: long_sleeve_shirt
    condition: long-sleeve
    motion: {profile: random_tilt, amplitude_cm: 20, max_speed_cm_s: 5}

  - id: tilt-cardigan
    kind: demo
    title: Arm motion, cardigan
    instructions: >
      Put the cardigan's sleeve on the end effector. Tilt the arm as before, the
      hand within 20 cm above or below the start.
    methods: [capacitive]
    start_heights_cm: [5]
    garment: cardigan
    condition: cardigan
    motion: {profile: random_tilt, amplitude_cm: 20, max_speed_cm_s: 5}

  - id: calibration
    kind: calibration
    title: Calibration sweep
    instructions: >
      Arm level and still. The robot descends to touch the arm, rises 15 cm at
      1 cm/s and descends again, at six places from the fist to the shoulder.
    locations_cm: [0, 10, 20, 30, 40, 50]
    start_height_cm: 15
    rise_cm: 15
    speed_cm_s: 1
    contact_delta_c_counts: 300
