# expect: 10:11 force_torque.driver no force_torque driver named 'ati-serial'; known: ati-can, ati-rdt, netft-can, sim
format: trialrunner.rig/1
id: lab
simulated: true
robot: {driver: sim}
capacitive:
  driver: touchboard
  params: {port: /dev/ttyACM0, baudrate: 115200, electrode: 0}
force_torque:
  driver: ati-serial
