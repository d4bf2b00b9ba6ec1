"""The trial engine: runs one attempt of a planned trial, clock-driven.

It knows nothing of threads or hardware: devices push samples into ``streams``,
the loop in ``attempt`` sleeps on the session clock, and every command goes
through the safety monitor. The same code runs a dry run on the simulated clock
and a live session on the wall clock.
"""

from trialrunner.engine.attempt import Engine, EngineConfig
from trialrunner.engine.result import AttemptResult
from trialrunner.engine.scene import Answer, OutcomeSource, Scene

__all__ = ["Answer", "AttemptResult", "Engine", "EngineConfig", "OutcomeSource", "Scene"]
