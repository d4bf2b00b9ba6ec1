# expect: 3:5 id the file is named P02.yaml; name it P03.yaml
format: trialrunner.participant/1
id: P03
number: 3
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
