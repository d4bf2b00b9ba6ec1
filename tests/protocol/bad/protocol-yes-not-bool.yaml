# expect: 12:15 blocks[0].recorded expected true or false, not 'yes' (in YAML 1.2, yes/no/on/off are text)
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
    recorded: yes
