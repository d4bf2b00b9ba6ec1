# expect: 2:9 format this is a participant file
format: trialrunner.participant/1
id: P01
number: 1
arm_length_cm: 68
fist_height_cm: 82
handedness: right
consent: {status: given, form_version: "1"}
