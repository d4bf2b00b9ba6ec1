"""The ways a session runs: each mode describes its session and hands it to the assembly.

``dry_run`` (simulated rig, simulated clock), ``emulated_rehearsal`` (the sensor
emulators and the sim robot on the wall clock), ``robot_rehearsal`` (a real arm, a
virtual participant) and ``bringup`` (``robot check`` and ``robot jog``: a real arm
before any session).
"""
