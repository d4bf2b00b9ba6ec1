"""``trialrunner protocol upgrade``: a ``/1`` protocol as a ``/2`` file.

Format ``/2`` reads every ``/1`` field with the same meaning, so the upgrade is the
``format`` line (comments, order and layout are kept); what makes it safe is the
check after it: the upgraded text must plan exactly the trials the original plans,
for several participant numbers and seeds, or nothing is written.
"""

from __future__ import annotations

import re

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, protocol_from_text
from trialrunner.inputs.protocol.model import FORMAT, FORMAT_2
from trialrunner.inputs.protocol.plan import plan_session

_FORMAT_LINE = re.compile(r"^format:[ \t]*([\"']?)trialrunner\.protocol/1\1[ \t]*(#.*)?$", re.M)
CHECK_NUMBERS = (1, 2, 3, 4, 5, 6)
CHECK_SEEDS = (0, 1, 12345)


def upgrade_text(loaded: LoadedProtocol) -> str:
    """The upgraded text of a loaded ``/1`` protocol (InputError if it cannot be)."""
    file = str(loaded.path)
    fmt = loaded.protocol.format
    if fmt != FORMAT:
        raise InputError([Problem(file, *loaded.document.locate(("format",)), "format",
                                  f"already {fmt}; nothing to upgrade")])  # fmt: skip
    new, n = _FORMAT_LINE.subn(lambda m: m.group(0).replace(FORMAT, FORMAT_2), loaded.text, 1)
    if n != 1:
        raise InputError([Problem(file, *loaded.document.locate(("format",)), "format",
                                  "write the format as a plain top-level line "
                                  f"'format: {FORMAT}' to upgrade it")])  # fmt: skip
    upgraded = protocol_from_text(new, loaded.path, loaded.tables)
    _same_plans(loaded, upgraded)
    return new


def _same_plans(old: LoadedProtocol, new: LoadedProtocol) -> None:
    for number in CHECK_NUMBERS:
        for seed in CHECK_SEEDS:
            a = plan_session(old.protocol, "SIM01", number, seed).trials
            b = plan_session(new.protocol, "SIM01", number, seed).trials
            specs_a = [_v1_spec(t.spec()) for t in a]
            specs_b = [_v1_spec(t.spec()) for t in b]
            if specs_a != specs_b:
                raise InputError(f"{old.path}: the upgraded protocol would plan participant "
                                 f"{number} (seed {seed}) differently; not upgraded")  # fmt: skip


_V2_SPEC_KEYS = ("session", "group", "factors", "lateral_offset_cm", "pull_end_cm", "limb",
                 "side", "task", "after_trial")  # fmt: skip


def _v1_spec(spec: dict[str, object]) -> dict[str, object]:
    return {k: v for k, v in spec.items() if k not in _V2_SPEC_KEYS}
