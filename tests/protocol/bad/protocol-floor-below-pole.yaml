# expect: 12:38 sensor_model.delta_c_floor_counts must be greater than -beta_counts (-4.681)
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
sensor_model: {delta_c_floor_counts: -5}
