# Another study: another garment (a smock with a long sleeve) over a fleece, trials
# shuffled across the whole block with the plan's seed, heights counterbalanced in a
# second block, a stricter force limit and a stricter repeat policy.
format: trialrunner.protocol/1
study:
  id: smock-randomized
  title: Smock dressing in random order
  version: 2.0.0
  approval: TEST-0003
  consent_form_version: "3"
safety: {force_limit_n: 6}
garments:
  smock: {description: long-sleeved smock, sleeve_length_cm: 60, opening_width_cm: 16}
clothing:
  fleece: {description: thin fleece jumper, thickness_cm: 0.6}
outcome_question:
  prompt: Is the whole arm in the sleeve?
  answers:
    - {key: y, outcome: dressed, label: "yes", success: true}
    - {key: p, outcome: partial, label: "partly: stopped at the elbow"}
    - {key: n, outcome: not-dressed, label: "no"}
repeat: {when: [aborted, fault, interrupted, partial], max_attempts: 2}
blocks:
  - id: shuffled
    kind: trial
    methods: [open_loop, capacitive]
    start_heights_cm: [4, 8, 12, 16]
    repetitions: 2
    garment: smock
    clothing: fleece
    order: {mode: randomized, within: block}
  - id: heights-latin
    kind: trial
    methods: [capacitive]
    start_heights_cm: [4, 8, 12, 16]
    garment: smock
    order: {mode: counterbalanced, factor: height}
    safety: {force_limit_n: 5}
