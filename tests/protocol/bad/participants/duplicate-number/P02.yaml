# expect: 4:9 number enrollment number 1 is already P01's
format: trialrunner.participant/1
id: P02
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
