# expect: 3:5 id SIM01 is reserved for simulated participants
format: trialrunner.participant/1
id: SIM01
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
