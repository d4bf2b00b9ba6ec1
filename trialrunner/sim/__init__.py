"""The simulated rig: participants, their arms and motion, garments, and the devices.

A dry run runs the real engine against these: ``SimWorld`` is the physics (one
participant at the rig, on the session clock) and ``devices`` are the ``sim``
backends of the robot, capacitive and force/torque roles.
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
