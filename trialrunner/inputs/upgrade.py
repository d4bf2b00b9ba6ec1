"""``trialrunner protocol upgrade``: a ``/1`` or ``/2`` protocol as a ``/2.1`` file.

Format ``/2.1`` reads every ``/1`` and ``/2`` field with the same meaning, so the
upgrade is the ``format`` line; comments and layout are kept, except comments that
the upgrade makes wrong: the comment on the format line itself (it described the old
format) is dropped, and a comment naming the old format names the new one. What
makes it safe is the check after it: the upgraded text must plan exactly the trials
the original plans, for several participant numbers and seeds, or nothing is
written. What the upgraded file still lacks for a dry run (e.g. the mapping of the
simulator's results onto the protocol's own outcome words) is said, with its line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import LoadedProtocol, protocol_from_text
from trialrunner.inputs.protocol.model import FORMAT, FORMAT_2, FORMAT_21
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.simulable import sim_problems

_FORMAT_LINE = re.compile(
    r"^format:[ \t]*([\"']?)(trialrunner\.protocol/(?:1|2))\1[ \t]*(#.*)?$", re.M
)
# The old format named in a comment (a line's own comment, or after a value).
_OLD_NAME = re.compile(r"trialrunner\.protocol/(?:1|2)(?![.\d])|\bformat /(?:1|2)(?![.\d])")
CHECK_NUMBERS = (1, 2, 3, 4, 5, 6)
CHECK_SEEDS = (0, 1, 12345)


@dataclass(frozen=True, slots=True)
class Upgrade:
    text: str
    notes: list[str]  # what the author must still add for a dry run (empty: it dry-runs)


def upgrade_text(loaded: LoadedProtocol) -> str:
    """The upgraded text of a loaded ``/1`` or ``/2`` protocol (InputError if it cannot be)."""
    return upgrade(loaded).text


def upgrade(loaded: LoadedProtocol) -> Upgrade:
    file = str(loaded.path)
    fmt = loaded.protocol.format
    if fmt not in (FORMAT, FORMAT_2):
        raise InputError([Problem(file, *loaded.document.locate(("format",)), "format",
                                  f"already {fmt}; nothing to upgrade")])  # fmt: skip
    new, n = _FORMAT_LINE.subn(f"format: {FORMAT_21}", loaded.text, 1)
    if n != 1:
        raise InputError([Problem(file, *loaded.document.locate(("format",)), "format",
                                  "write the format as a plain top-level line "
                                  f"'format: {fmt}' to upgrade it")])  # fmt: skip
    new = "\n".join(_comment_fixed(line) for line in new.split("\n"))
    upgraded = protocol_from_text(new, loaded.path, loaded.tables)
    _same_plans(loaded, upgraded)
    notes = [
        f"{p}; the upgraded file checks and plans, but a dry run needs this"
        for p in sim_problems(upgraded)
    ]
    return Upgrade(new, notes)


def _comment_fixed(line: str) -> str:
    """A comment naming the old format names the new one (a value is never changed)."""
    at = _comment_start(line)
    if at < 0:
        return line
    return line[:at] + _OLD_NAME.sub(_renamed, line[at:])


def _renamed(m: re.Match[str]) -> str:
    return f"format /{FORMAT_21.rsplit('/', 1)[1]}" if m.group(0).startswith("format") \
        else FORMAT_21  # fmt: skip


def _comment_start(line: str) -> int:
    """Where a YAML comment starts on the line (-1: none), outside quotes."""
    quote = ""
    for i, c in enumerate(line):
        if quote:
            quote = "" if c == quote else quote
        elif c in "'\"":
            quote = c
        elif c == "#" and (i == 0 or line[i - 1] in " \t"):
            return i
    return -1


def _same_plans(old: LoadedProtocol, new: LoadedProtocol) -> None:
    keep_v2 = old.protocol.format != FORMAT
    for number in CHECK_NUMBERS:
        for seed in CHECK_SEEDS:
            sessions = range(1, max(1, len(old.protocol.design.sessions)) + 1)
            for session in sessions:
                a = plan_session(old.protocol, "SIM01", number, seed, session).trials
                b = plan_session(new.protocol, "SIM01", number, seed, session).trials
                specs_a = [_old_spec(t.spec(), keep_v2) for t in a]
                specs_b = [_old_spec(t.spec(), keep_v2) for t in b]
                if specs_a != specs_b:
                    raise InputError(f"{old.path}: the upgraded protocol would plan "
                                     f"participant {number} (seed {seed}) differently; "
                                     "not upgraded")  # fmt: skip


_V2_SPEC_KEYS = ("session", "group", "factors", "lateral_offset_cm", "pull_end_cm", "limb",
                 "side", "task", "after_trial")  # fmt: skip
_V21_SPEC_KEYS = ("vocabulary", "from_participant")


def _old_spec(spec: dict[str, object], keep_v2: bool) -> dict[str, object]:
    drop = _V21_SPEC_KEYS if keep_v2 else _V21_SPEC_KEYS + _V2_SPEC_KEYS
    return {k: v for k, v in spec.items() if k not in drop}
