"""Protocol fields set by dotted path behave like the same line in the file."""

from __future__ import annotations

import pytest

from trialrunner.inputs.loader import load_protocol
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.sweep.fields import FieldPathError, set_field

from .conftest import TINY


def _plan_kp(data: dict[str, object]) -> dict[str, float]:
    plan = plan_session(Protocol.model_validate(data), "SIM01", 1, 0)
    return {f"{t.block}/{t.method}": t.controller.kp for t in plan.trials}


def test_study_level_field_reaches_every_block_without_its_own() -> None:
    base = load_protocol(TINY)
    data = set_field(base.document.data, base.protocol, "controller.kp", 0.7)
    assert base.document.data.get("controller") is None  # the original is untouched
    assert set(_plan_kp(data).values()) == {0.7}


def test_block_field_by_id_or_index_overrides_only_that_block() -> None:
    base = load_protocol(TINY)
    by_id = set_field(base.document.data, base.protocol, "blocks.tilt.controller.kp", 0.9)
    by_index = set_field(base.document.data, base.protocol, "blocks.1.controller.kp", 0.9)
    assert by_id == by_index
    kp = _plan_kp(by_id)
    assert kp == {"trials/open_loop": 0.3, "trials/capacitive": 0.3, "tilt/capacitive": 0.9}


def test_a_method_from_the_defaults_keeps_its_law_and_its_own_gain_wins() -> None:
    base = load_protocol(TINY)
    data = set_field(base.document.data, base.protocol, "methods.capacitive.controller.kp", 1.1)
    data = set_field(data, Protocol.model_validate(data), "controller.kp", 0.2)
    p = Protocol.model_validate(data)
    assert p.methods["capacitive"].law == "capacitive_pd"
    assert _plan_kp(data) == {"trials/open_loop": 0.2, "trials/capacitive": 1.1,
                              "tilt/capacitive": 1.1}  # fmt: skip


@pytest.mark.parametrize(
    ("path", "message"),
    [
        ("controller.kpp", "controller has no field 'kpp'; fields: rate_hz"),
        ("blocks.nope.motion.amplitude_cm", "blocks has no item with id 'nope'; ids: trials, tilt"),
        ("blocks.7.motion", "blocks has 2 items; 7 is out of range"),
        ("methods.pd.law", "methods has no 'pd'; defined: open_loop, capacitive"),
        ("controller.kp.x", "controller.kp is a value (0.3); it has no field 'x'"),
    ],
)
def test_a_path_that_names_no_field_says_what_exists(path: str, message: str) -> None:
    base = load_protocol(TINY)
    with pytest.raises(FieldPathError, match="^" + message.replace("(", r"\(").replace(")", r"\)")):
        set_field(base.document.data, base.protocol, path, 1)
