"""The protocol language: models, loading, planning."""

from trialrunner.protocol.model import FORMAT, Protocol
from trialrunner.protocol.plan import Plan, PlannedTrial, canonical_sha256, plan_session

__all__ = ["FORMAT", "Plan", "PlannedTrial", "Protocol", "canonical_sha256", "plan_session"]
