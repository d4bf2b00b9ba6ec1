# yaml-language-server: $schema=../docs/protocol.schema.json
# Design (c): a haptic-perception study with straight (open-loop) pulls.
# Start positions above, level with and beside the fist (a conditions table,
# haptic-start-positions.csv, as a PsychoPy loop reads one) crossed with the pull's
# end (the forearm only, or the whole arm) and the elbow's posture (bent or
# straight, instructed by the operator). The operator answers missed / caught /
# good; a dry run answers through the declared mapping from the simulator's result.
# ASSUMPTION: "above" starts 10 cm above the top of the fist; "level with the fist"
#   puts the plate's underside at the height of the fist's top (start_height_cm 0),
#   12 cm to the side (directly in front, a straight pull would run into the fist);
#   "beside" starts 5 cm below the fist's top and 15 cm to the side (robot's left).
# A forearm-only pull ends at the participant's elbow: the registry entry's
# forearm_length_cm (fist to elbow), a format /2.1 participant value; a participant
# without it cannot be planned, and says which file to add it to.
# ASSUMPTION: the simulator's arm is always straight; the elbow variable is recorded
#   in every trial and dry runs simulate both levels alike (in_simulation: ignore).
format: trialrunner.protocol/2.1

study:
  id: haptic-pulls
  title: Perceiving straight pulls from different start positions
  version: 0.1.0
  approval: "IRB protocol (reference held by the lab)"
  consent_form_version: "1"
  arm: right

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

variables:
  start_position:
    description: name of the start position (above, level, beside the fist)
    in_simulation: ignore
    levels: [above, level, beside]
  elbow:
    description: the participant's elbow, bent about 90 degrees or straight
    in_simulation: ignore
    levels: [bent, straight]

outcome_question:
  prompt: How did the sleeve go on?
  answers:
    - {key: m, outcome: missed, label: "missed: the opening passed the fist"}
    - {key: c, outcome: caught, label: "caught: the sleeve caught or stopped short"}
    - {key: g, outcome: good, label: "good: the sleeve went on as far as pulled", success: true}
  from_simulation: {success: good, caught: caught, missed: missed}

measures:
  felt:
    type: choice
    prompt: Where did you first feel the sleeve?
    options:
      - {key: h, value: hand, label: on the hand}
      - {key: f, value: forearm, label: on the forearm}
      - {key: n, value: nowhere, label: did not feel it}
  confidence:
    type: number
    prompt: How sure are you (0 to 100 %)?
    min: 0
    max: 100
    unit: "%"
    integer: true

stopping_rules:
  - id: three-misses
    scope: block
    count: {outcome: [missed]}
    threshold: 3

blocks:
  - id: brief
    kind: instructions
    title: What the participant does
    text: >
      Hold the arm as instructed for each trial (elbow bent or straight). The robot
      pulls a sleeve straight along the arm. Afterwards, say where you first felt it.

  - id: pulls
    kind: trial
    title: Straight pulls (3 start positions × 2 pull ends × 2 elbow postures)
    instructions: Arm forward, fist at the mark; elbow as the screen says.
    methods: [open_loop]
    garment: gown
    conditions_file: haptic-start-positions.csv
    factors:
      pull_end_cm: [participant.forearm_length_cm, 70]
      elbow: [straight, bent]
    order: {mode: randomized, within: block}
    after_trial: [felt, confidence]
