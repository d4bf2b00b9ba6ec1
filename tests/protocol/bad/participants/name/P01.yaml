# expect: 5:1 name unknown field 'name'; the registry holds no identifying data
format: trialrunner.participant/1
id: P01
number: 1
name: Jane Roe
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
