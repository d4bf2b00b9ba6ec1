"""The protocol language: models, loading, planning."""

from trialrunner.inputs.protocol.model import FORMAT, Protocol
from trialrunner.inputs.protocol.plan import Plan, PlannedTrial, canonical_sha256, plan_session

__all__ = ["FORMAT", "Plan", "PlannedTrial", "Protocol", "canonical_sha256", "plan_session"]
