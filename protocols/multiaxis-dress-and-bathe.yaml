# yaml-language-server: $schema=../docs/protocol.schema.json
# Design (a): a multi-electrode capacitive study that dresses a sleeve and wipes
# (bathes) an arm and a leg while the limb moves, from lateral as well as vertical
# start offsets. Expressible, checked and planned; a dry run refuses it with the
# field of each thing the simulator cannot stand in for (the multi-electrode
# sensor, the wiping task, the leg), instead of simulating a sleeve on an arm.
# ASSUMPTION: six electrodes (as in multi-electrode capacitive tools); the engine's
#   control law still uses one distance estimate.
# ASSUMPTION: "the limb moves" is the random tilt of the paper's demos, 10 cm.
# ASSUMPTION: a washcloth is a garment entry (its size); `task: wiping` says how it
#   is used.
# The bathing blocks ask their own question (format /2.1), in bathing words; the
# dressing block asks the protocol's. ASSUMPTION: the three bathing outcomes below.
format: trialrunner.protocol/2.1

study:
  id: multiaxis-dress-and-bathe
  title: Multi-electrode capacitive sensing for dressing and bathing
  version: 0.1.0
  approval: "IRB protocol (reference held by the lab)"
  consent_form_version: "1"
  arm: right

capacitive_sensor:
  electrodes: 6
  description: six-electrode capacitive array around the tool (multi-axis sensing)

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20
  washcloth:
    description: wet washcloth held flat under the tool
    sleeve_length_cm: 20
    opening_width_cm: 20

motions:
  moving:
    profile: random_tilt
    amplitude_cm: 10
    max_speed_cm_s: 5

blocks:
  - id: dress-sleeve
    kind: trial
    title: Dressing the sleeve while the arm moves (vertical × lateral offsets)
    methods: [capacitive]
    garment: gown
    factors:
      start_height_cm: [5, 10]
      lateral_offset_cm: [-5, 0, 5]
      motion: [moving]
    order: {mode: randomized, within: block}

  - id: bathe-arm
    kind: trial
    task: wiping
    title: Wiping the arm while it moves
    methods: [capacitive]
    garment: washcloth
    factors:
      limb: [arm]
      start_height_cm: [5, 10]
      lateral_offset_cm: [0, 5]
      motion: [moving]
    outcome_question: &bathing
      prompt: Is the wiped skin clean?
      answers:
        - {key: c, outcome: clean, label: clean along the whole pass, success: true}
        - {key: p, outcome: partly, label: streaks or dry patches left}
        - {key: m, outcome: untouched, label: the cloth did not touch the skin}
      from_simulation: {success: clean, caught: partly, missed: untouched}

  - id: bathe-leg
    kind: trial
    task: wiping
    title: Wiping the leg while it moves
    methods: [capacitive]
    garment: washcloth
    factors:
      limb: [leg]
      start_height_cm: [5, 10]
      lateral_offset_cm: [0, 5]
      motion: [moving]
    outcome_question: *bathing
