"""docs/sweeps.md describes every field of the sweep file and every table column."""

from __future__ import annotations

from trialrunner.sweep.model import Axis, Power, Sweep
from trialrunner.sweep.table import ATTEMPT_COLUMNS, DICTIONARY

from .conftest import REPO


def test_every_field_and_column_is_documented() -> None:
    text = (REPO / "docs/sweeps.md").read_text()
    for model in (Sweep, Axis, Power):
        for name in model.model_fields:
            assert f"| `{name}` |" in text, name
    for column in (*ATTEMPT_COLUMNS, *DICTIONARY):
        assert f"`{column}`" in text, column
    assert set(ATTEMPT_COLUMNS) <= set(DICTIONARY)  # the data dictionary has them all
