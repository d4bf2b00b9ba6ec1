format: trialrunner.participant/1
id: P03
number: 3
arm_length_cm: 71
fist_height_cm: 79.5
handedness: right
consent: {status: pending, form_version: "1"}
