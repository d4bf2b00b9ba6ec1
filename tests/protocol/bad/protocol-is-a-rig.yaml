# expect: 2:9 format this is a rig file
format: trialrunner.rig/1
id: sim
description: Simulated PR2-like arm, Touch Board and ATI Mini45 (dry runs)
simulated: true
robot:
  driver: sim
  params: {}
capacitive:
  driver: sim
  params: {rate_hz: 100}
force_torque:
  driver: sim
  params: {rate_hz: 100}
limits:
  force_limit_n: 10
  max_speed_cm_s: 10
workcell:
  fist_x_cm: 60
  fist_y_cm: -50
  lead_in_cm: 5
  clearance_cm: 25
