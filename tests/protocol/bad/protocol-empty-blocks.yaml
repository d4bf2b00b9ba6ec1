# expect: 6:1 blocks at least 1 item
format: trialrunner.protocol/1
study: {id: bad-case, title: Bad case, version: "1", approval: none, consent_form_version: "1"}
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
blocks: []
