"""The ways a session runs: each mode describes its session and hands it to the assembly.

``dry_run`` (simulated rig, simulated clock), ``emulated_rehearsal`` (the sensor
emulators and the sim robot on the wall clock), ``robot_rehearsal`` (a real arm, a
virtual participant), ``console`` (``trialrunner run``; its request checked in
``run_request``), ``resume`` (dispatch on the manifest's mode) and ``bringup``
(``robot check`` and ``robot jog``: a real arm before any session). Each recipe is
short: the world of each kind of rig is ``worlds``, who takes part and their plan
``common``, a dry run under scheduled faults ``faults``.
"""
