# expect: 9:42 capacitive.params.baudrate Input should be 57600 or 115200
format: trialrunner.rig/1
id: lab
description: a Touch Board at a baud rate it does not speak
simulated: true
robot: {driver: sim}
capacitive:
  driver: touchboard
  params: {port: /dev/ttyACM0, baudrate: 9600}
force_torque: {driver: sim}
