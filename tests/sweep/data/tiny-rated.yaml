# A tiny format /2.1 protocol for the sweep tests: two capacitive trials at kept
# distances of 4 and 6 cm, each followed by a comfort rating whose response model has
# no noise (comfort = 2 + 0.5 per cm), so every simulated answer is known.
format: trialrunner.protocol/2.1
study:
  id: tiny-rated
  title: Sweep test protocol with a rating
  version: "1"
  approval: tests only
  consent_form_version: "1"
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
measures:
  comfort:
    type: likert
    prompt: How comfortable was that?
    points: 7
    anchors:
      - {point: 1, label: very uncomfortable}
      - {point: 7, label: very comfortable}
    simulation: {mean: 2, slopes: {d_desired_cm: 0.5}, noise_sd: 0}
blocks:
  - id: trials
    kind: trial
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    factors: {d_desired_cm: [4, 6]}
    after_trial: [comfort]
