# expect: 9:1 notes names, e-mails, birth dates, notes are not accepted
format: trialrunner.participant/1
id: P01
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: given, form_version: "1"}
notes: came with her husband
