# expect: 14:3 outcome_question.answers no answer has success: true
format: trialrunner.protocol/1
study: {id: bad-case, title: Bad case, version: "1", approval: none, consent_form_version: "1"}
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
blocks:
  - id: trials
    kind: trial
    methods: [open_loop, capacitive]
    start_heights_cm: [5, 10]
    garment: gown
outcome_question:
  prompt: Dressed?
  answers:
    - {key: s, outcome: dressed, label: "yes"}
    - {key: n, outcome: not-dressed, label: "no"}
