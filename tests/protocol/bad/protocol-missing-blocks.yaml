# expect: 2:1 blocks required field is missing
format: trialrunner.protocol/1
study: {id: bad-case, title: Bad case, version: "1", approval: none, consent_form_version: "1"}
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
