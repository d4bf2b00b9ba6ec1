# A real-hardware rig (not opened by these tests) with a stricter hard force maximum.
format: trialrunner.rig/1
id: lab-5n
description: Touch Board on USB, ATI Mini45 on a Net CAN OEM board
robot: {driver: sim}
capacitive: {driver: touchboard, params: {port: /dev/ttyACM0, baudrate: 115200, electrode: 0}}
force_torque: {driver: ati-can, params: {channel: can0, bitrate: 250000, base_id: 0x20}}
simulated: true
limits: {force_limit_n: 5, max_speed_cm_s: 8}
