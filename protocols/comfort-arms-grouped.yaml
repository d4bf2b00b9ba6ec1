# yaml-language-server: $schema=../docs/protocol.schema.json
# Format /2.1 example: grouped counterbalancing. Each arm is a unit of four blocks
# (a practice pull, two trial blocks, then that arm's workload questionnaire), and
# the two units swap places by participant number (a balanced Latin square over the
# units): odd-numbered participants do the right arm first, even-numbered ones the
# left. The practice travels with its arm; the rest between the arms stays between
# them, wherever the units go. The comfort rating has a response model, so a dry
# run or a sweep rehearses the analysis (comfort falls as the kept distance shrinks).
# ASSUMPTION: two blocks per arm, one per speed, each crossing 3 kept distances with
#   2 repetitions (12 recorded trials per arm).
# ASSUMPTION: the response model below is a rehearsal aid, not a prediction: 2 + 0.5
#   points per cm of kept distance, 0.5 lower at 10 cm/s, noise SD 0.8 points.
format: trialrunner.protocol/2.1

study:
  id: comfort-arms-grouped
  title: Comfort of capacitive dressing on both arms, arm order counterbalanced
  version: 0.1.0
  approval: "IRB protocol (reference held by the lab)"
  consent_form_version: "1"
  arm: right

controller: {rate_hz: 10, kp: 0.3, kd: 0.2, d_desired_cm: 5, settling_s: 1.5}

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

measures:
  comfort:
    type: likert
    prompt: How comfortable was that trial for you?
    points: 7
    anchors:
      - {point: 1, label: very uncomfortable}
      - {point: 7, label: very comfortable}
    simulation:
      mean: 2
      slopes: {d_desired_cm: 0.5}
      levels: {pace: {fast: -0.5}}
      noise_sd: 0.8
  workload:
    type: nasa_tlx

variables:
  pace:
    description: the block's pulling speed, named (slow 5 cm/s, fast 10 cm/s)
    in_simulation: ignore
    levels: [slow, fast]

design:
  block_order:
    mode: latin_square
    units:
      - [practice-right, right-slow, right-fast, tlx-right]
      - [practice-left, left-slow, left-fast, tlx-left]

stopping_rules:
  - id: two-force-stops
    scope: session
    count: {stop_reason: force_limit}
    threshold: 2
    consecutive: true

blocks:
  - id: welcome
    kind: instructions
    text: >
      The robot will pull a hospital gown's sleeve onto one arm, then the other.
      After each pull we ask how comfortable it was (1 to 7). Say stop at any time.

  - id: practice-right
    kind: practice
    instructions: Right arm straight, fist at the mark.
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    factors: {side: [right]}
  - id: right-slow
    kind: trial
    instructions: Right arm straight, fist at the mark, keep still.
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    repetitions: 2
    factors: {side: [right], pace: [slow], speed_cm_s: [5], d_desired_cm: [3, 5, 7]}
    order: {mode: randomized, within: block}
    after_trial: [comfort]
  - id: right-fast
    kind: trial
    instructions: Right arm straight, fist at the mark, keep still.
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    repetitions: 2
    factors: {side: [right], pace: [fast], speed_cm_s: [10], d_desired_cm: [3, 5, 7]}
    order: {mode: randomized, within: block}
    after_trial: [comfort]
  - id: tlx-right
    kind: questionnaire
    title: Workload, right arm
    measures: [workload]

  - id: rest
    kind: break
    duration_s: 120
    text: Two minutes' rest. The participant may lower the arm.

  - id: practice-left
    kind: practice
    instructions: Left arm straight, fist at the mark.
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    factors: {side: [left]}
  - id: left-slow
    kind: trial
    instructions: Left arm straight, fist at the mark, keep still.
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    repetitions: 2
    factors: {side: [left], pace: [slow], speed_cm_s: [5], d_desired_cm: [3, 5, 7]}
    order: {mode: randomized, within: block}
    after_trial: [comfort]
  - id: left-fast
    kind: trial
    instructions: Left arm straight, fist at the mark, keep still.
    methods: [capacitive]
    start_heights_cm: [10]
    garment: gown
    repetitions: 2
    factors: {side: [left], pace: [fast], speed_cm_s: [10], d_desired_cm: [3, 5, 7]}
    order: {mode: randomized, within: block}
    after_trial: [comfort]
  - id: tlx-left
    kind: questionnaire
    title: Workload, left arm
    measures: [workload]
