# expect: 9:26 blocks[0].methods[1] unknown method 'capacitve'; defined: capacitive, open_loop
format: trialrunner.protocol/1
study: {id: bad-case, title: Bad case, version: "1", approval: none, consent_form_version: "1"}
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
blocks:
  - id: trials
    kind: trial
    methods: [open_loop, capacitve]
    start_heights_cm: [5, 10]
    garment: gown
