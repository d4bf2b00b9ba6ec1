# expect: 4:1 simulated robot uses the 'sim' driver: set simulated: true
format: trialrunner.rig/1
id: lab
simulated: false
robot: {driver: sim}
capacitive: {driver: touchboard, params: {port: /dev/ttyACM0}}
force_torque: {driver: ati-rdt, params: {host: 192.168.1.1}}
