"""Writing a fitted sensor model into a rig file's ``calibration:`` section.

The rig is a hand-edited YAML file with comments, so it is edited as text: only the
``alpha_cm`` / ``beta_counts`` lines (and a provenance comment) of the top-level
``calibration:`` block change, everything else stays byte-identical. A block in flow
style (``calibration: {...}``) or ``calibration: null`` is rewritten in block style.
The result is validated as a rig before it replaces the file, atomically (temporary
file in the same folder, fsync, ``os.replace``), so a failure leaves the old file.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path
from typing import Any

import yaml

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.files import parse_file
from trialrunner.inputs.rig import Rig

_TOP = re.compile(r"^calibration\s*:(?P<rest>.*)$")
_CHILD = re.compile(r"^(?P<indent>[ \t]+)(?P<key>[A-Za-z_][\w]*)\s*:")
_MARK = "# fitted by trialrunner calibrate fit"


def _block_end(lines: list[str], start: int) -> int:
    """Index after the last line belonging to the block whose key is on ``start``."""
    end = start + 1
    while end < len(lines):
        text = lines[end]
        if text.strip() and not text[0].isspace() and not text.lstrip().startswith("#"):
            break
        end += 1
    # Trailing blank/comment lines at column 0 belong to what follows.
    while end > start + 1 and (not lines[end - 1].strip() or lines[end - 1].startswith("#")):
        end -= 1
    return end


def _new_lines(values: dict[str, float], comment: str, indent: str, nl: str) -> list[str]:
    out = [f"{indent}{_MARK}: {comment}{nl}"]
    out += [f"{indent}{k}: {v:.6g}{nl}" for k, v in values.items()]
    return out


def updated_text(text: str, values: dict[str, float], comment: str) -> str:
    """``text`` with ``values`` set under the top-level ``calibration:`` key."""
    lines = text.splitlines(keepends=True)
    nl = "\r\n" if lines and lines[0].endswith("\r\n") else "\n"
    start = next((i for i, s in enumerate(lines) if _TOP.match(s.rstrip("\r\n"))), None)
    if start is None:
        tail = "" if not lines or lines[-1].endswith("\n") else nl
        return text + tail + f"calibration:{nl}" + "".join(_new_lines(values, comment, "  ", nl))
    match = _TOP.match(lines[start].rstrip("\r\n"))
    assert match is not None
    rest = match.group("rest").split("#", 1)[0].strip()
    end = _block_end(lines, start)
    if rest:  # flow style or null: rewrite as a block, keeping the other keys
        current: Any = yaml.safe_load(rest)
        kept = {k: v for k, v in (current or {}).items() if k not in values}
        body = [
            f"  {k}: {yaml.safe_dump(v, default_flow_style=True).strip()}{nl}"
            for k, v in kept.items()
        ]
        body = [b.replace("\n...", "") for b in body]
        block = [f"calibration:{nl}", *_new_lines(values, comment, "  ", nl), *body]
        return "".join(lines[:start] + block + lines[end:])
    children = lines[start + 1 : end]
    indent = next((m.group("indent") for s in children if (m := _CHILD.match(s))), "  ")
    kept_lines = [
        s
        for s in children
        if not ((m := _CHILD.match(s)) and m.group("key") in values)
        and not s.strip().startswith(_MARK)
    ]
    block = [lines[start], *_new_lines(values, comment, indent, nl), *kept_lines]
    return "".join(lines[:start] + block + lines[end:])


def write_calibration(rig_path: Path, alpha_cm: float, beta_counts: float, comment: str) -> None:
    """Set the rig's fitted ``alpha_cm`` and ``beta_counts``; validate; replace atomically."""
    try:
        text = rig_path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(
            [Problem(str(rig_path), 0, 0, "", f"cannot read the rig: {exc}")]
        ) from None
    new = updated_text(text, {"alpha_cm": alpha_cm, "beta_counts": beta_counts}, comment)
    parse_file(Rig, new, str(rig_path))  # the strict loader: problems name their line
    fd, tmp = tempfile.mkstemp(prefix=f".{rig_path.name}.", dir=rig_path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(new)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, rig_path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
