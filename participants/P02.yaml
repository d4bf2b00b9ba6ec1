format: trialrunner.participant/1
id: P02
number: 2
arm_length_cm: 74.5
fist_height_cm: 85
handedness: left
consent: {status: given, form_version: "1"}
