# A format /2 protocol for "every answer is kept": instructions, two trials with a
# rating after each, a break, a questionnaire (a choice, a number, the NASA-TLX, a text).
format: trialrunner.protocol/2

study:
  id: console-answers
  title: Console answers kept test (two trials)
  version: 1.0.0
  approval: "not for participants: console tests only"
  consent_form_version: "1"

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

measures:
  comfort:
    type: likert
    prompt: How comfortable was it?
    points: 5
    anchors: [{point: 1, label: not at all}, {point: 5, label: very}]
  felt:
    type: choice
    prompt: Where did you feel it first?
    options:
      - {key: h, value: hand, label: on the hand}
      - {key: n, value: nowhere, label: nowhere}
  effort:
    type: number
    prompt: How much effort was it?
    min: 0
    max: 10
    integer: true
  workload:
    type: nasa_tlx
  remarks:
    type: text
    prompt: Anything else?
    max_length: 40

blocks:
  - id: hello
    kind: instructions
    title: Welcome
    text: Tell the participant the robot will pull a sleeve onto the right arm.
  - id: trials
    kind: trial
    methods: [open_loop]
    start_heights_cm: [5, 10]
    garment: gown
    after_trial: [comfort]
  - id: rest
    kind: break
    duration_s: 3
    text: A short rest.
  - id: after
    kind: questionnaire
    title: After the trials
    measures: [felt, effort, workload, remarks]
