"""The simulated rig: participants, their arms and motion, garments, and the devices.

A dry run runs the real engine against these: ``SimWorld`` is the physics (one
participant at the rig, on the session clock) and ``devices`` are the ``sim``
backends of the robot, capacitive and force/torque roles. No outcome is scripted:
the world never reads a trial's height, method or condition, and outcomes follow
from where the robot really is relative to the arm, what the sensor reads there and
what the engine does with it. But some constants were fitted so that the paper's
results come out (the garment geometry behind the open-loop split by height, the
start-of-motion sag, the between-person sensor spread): those findings are not
predictions. ``constants.py`` holds every constant with its provenance;
``docs/validation.md`` says which findings are fitted and which are predicted.

Modules (each docstring gives its equations and where the numbers come from):
``constants`` (every constant, its unit and provenance, overridable by name),
``participants`` (who: anthropometrics, coupling, how they move), ``arm`` (the
tapered arm's top surface and the plate's distance to it), ``motion`` (the hand's
vertical offset over a trial), ``manipulator`` (the compliant low-gain end
effector: lag and start-of-motion sag), ``garment`` (the sleeve opening, what the
fist does to it, drag and catch forces), ``sensing`` (FDAT counts from distance),
``noise`` (cheap deterministic noise), ``behaviour`` (sudden movements, drift,
learning, a fallible operator, drop-out), ``world`` (all of it on one clock) and
``devices`` (the robot, Touch Board and F/T backends, with fault injection).
"""

from trialrunner.sim.participants import (
    Body,
    SimParticipant,
    parse_sim_id,
    sample_participant,
    sim_id,
)
from trialrunner.sim.world import SimWorld, TrialTruth

__all__ = [
    "Body",
    "SimParticipant",
    "SimWorld",
    "TrialTruth",
    "parse_sim_id",
    "sample_participant",
    "sim_id",
]
