# expect: 9:1 date_of_birth unknown field 'date_of_birth'; the registry holds no identifying data
format: trialrunner.participant/1
id: P01
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
date_of_birth: 1990-04-01
