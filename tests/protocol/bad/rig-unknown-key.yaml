# expect: 8:1 port unknown field 'port'; allowed here: format, id, description
format: trialrunner.rig/1
id: sim
simulated: true
robot: {driver: sim}
capacitive: {driver: sim}
force_torque: {driver: sim}
port: /dev/ttyUSB0
