# expect: 8:25 limits.force_limit_n should be a valid number
format: trialrunner.rig/1
id: sim
simulated: true
robot: {driver: sim}
capacitive: {driver: sim}
force_torque: {driver: sim}
limits: {force_limit_n: ten newtons}
