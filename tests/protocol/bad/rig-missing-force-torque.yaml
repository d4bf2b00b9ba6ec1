# expect: 2:1 force_torque required field is missing
format: trialrunner.rig/1
id: sim
simulated: true
robot: {driver: sim}
capacitive: {driver: sim}
