# The seed study's robot: a PR2 (ROS 1) driven over rosbridge, with the Touch Board
# and an ATI Mini45 on a Net F/T box. Bring-up (docs/robots.md):
#
#   trialrunner robot check --rig rigs/pr2-rosbridge.yaml       # moves nothing
#   trialrunner robot jog --rig rigs/pr2-rosbridge.yaml --dz-cm 1
#
# On the PR2: roslaunch rosbridge_server rosbridge_websocket.launch, and the right
# arm's JTCartesianController (pr2_manipulation_controllers / robot_mechanism_controllers
# JTCartesianController, loaded as r_cart) running with low gains.
#
# CHECK ON THE ROBOT before anyone sits down — every line marked CHECK is this
# lab's value, not a default that is known to be right:
format: trialrunner.rig/1
id: pr2-rosbridge
description: PR2 right arm over rosbridge (ROS 1), Touch Board, ATI Mini45 on a Net F/T (RDT)
simulated: false
robot:
  driver: rosbridge
  params:
    url: ws://pr2:9090                       # CHECK: the PR2's rosbridge host and port
    command_topic: /r_cart/command_pose       # CHECK: the controller's pose setpoint topic
    command_type: geometry_msgs/PoseStamped   # ROS 1 spelling: ROS 1 headers are sent
    state_topic: /r_cart/state/x              # CHECK: the controller's measured tool pose
    frame_id: torso_lift_link                 # CHECK: the controller's root link
    state_timeout_s: 0.25                     # r_cart publishes state at ~100 Hz; CHECK the rate
    # position_resolution_m (default 0.0001): how closely the arm settles on a held
    # setpoint; robot jog waits for it. If jog says the arm did not settle within it
    # while the arm follows, measure the steady-state error with jog --json (miss_m)
    # and set it here (CHECK: low gains and the arm's weight leave an offset).
    # No halt service: the PR2's cartesian controller holds the last setpoint. Its own
    # command timeout, the runstop and the arm's low gains are the hardware layer.
capacitive:
  driver: touchboard
  params:
    port: /dev/ttyACM0                        # CHECK: trialrunner devices lists the ports
    baudrate: 115200
    electrode: 0                              # CHECK: the electrode the plate is wired to
    nominal_rate_hz: 100
force_torque:
  driver: ati-rdt
  params:
    host: 192.168.1.1                         # CHECK: the Net F/T box's address
    port: 49152
    counts_per_force: 1000000                 # CHECK: from the box's calibration page
    counts_per_torque: 1000000
    rate_hz: 1000
limits:
  force_limit_n: 10
  max_speed_cm_s: 10                          # the arm may be slower; never faster
  max_tool_tilt_deg: 5
  max_following_error_cm: 5                   # CHECK: the PR2 on low gains lags 1-2 cm
  following_error_s: 0.5
  workspace_box:                              # x, y around the fist; z above the floor
    {x_min_cm: -30, x_max_cm: 110, y_min_cm: -30, y_max_cm: 30, z_min_cm: 40, z_max_cm: 160}
watchdogs:
  stale_robot_state_s: 0.25                   # r_cart/state/x arrives at ~100 Hz
workcell:                                     # CHECK: measured in torso_lift_link (robot check)
  fist_x_cm: 60
  fist_y_cm: -50
  lead_in_cm: 5
  clearance_cm: 25
  floor_z_cm: -80                             # CHECK: torso_lift_link is 0.74-1.05 m above
                                              # the floor with the torso down/up
  tool_orientation_xyzw: [0, 0, 0, 1]         # CHECK: r_cart's tool as robot check reads it.
  # Measure it, never copy it: put the gripper in the trial's pose (tool down for
  # dressing), run `trialrunner robot check --rig THIS --json` and write its
  # [qx, qy, qz, qw] here. A tool-down PR2 gripper in torso_lift_link is about 180°
  # from this identity; the check refuses a tool more than max_tool_tilt_deg off.
