# expect: 8:19 consent.status should be 'given', 'pending' or 'withdrawn' (got 'yes')
format: trialrunner.participant/1
id: P01
number: 1
arm_length_cm: 70
fist_height_cm: 80
handedness: right
consent: {status: yes, form_version: "1"}
