# expect: 3:5 id an upper-case letter
format: trialrunner.participant/1
id: p01
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
