"""The per-sample named tuples built field by field (``tuple.__new__``, no generated
``__new__``: sim/devices.py, safety/monitor.py, engine/attempt.py) have the fields
those places give. A field added to one of these types must be added there too:
this fails first."""

from __future__ import annotations

from trialrunner.safety.monitor import GateResult, Tared
from trialrunner.sim.devices import ReceivedCommand
from trialrunner.types import CapacitanceFrame, ForceSample, Pose


def test_the_tuples_built_field_by_field_have_the_fields_given() -> None:
    assert ForceSample._fields == ("t", "force", "torque", "status", "sequence")
    assert CapacitanceFrame._fields == ("t", "raw_counts", "channels")
    assert Pose._fields == ("position", "orientation")
    assert ReceivedCommand._fields == ("t", "target")
    assert Tared._fields == ("force", "torque", "magnitude_n")
    assert GateResult._fields == ("sent", "clamped", "t")


def test_a_sample_built_field_by_field_is_the_one_the_constructor_makes() -> None:
    new = tuple.__new__
    made = new(ForceSample, (1.5, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3), 0, 7))
    assert made == ForceSample(1.5, (1.0, 2.0, 3.0), (0.1, 0.2, 0.3), 0, 7)
    assert type(made) is ForceSample and made.sequence == 7
    frame = new(CapacitanceFrame, (0.25, 612, ()))
    assert frame == CapacitanceFrame(0.25, 612) and type(frame) is CapacitanceFrame
    pose = new(Pose, ((0.1, 0.2, 0.3), Pose._field_defaults["orientation"]))
    assert pose == Pose((0.1, 0.2, 0.3)) and pose.orientation is Pose((0, 0, 0)).orientation
