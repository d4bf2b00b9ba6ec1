# expect: 3:5 id does not follow the registry's pattern: 'P' and 1 to 6 digits
format: trialrunner.participant/1
id: JD01
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
