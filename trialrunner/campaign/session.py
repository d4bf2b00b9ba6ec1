"""One campaign session: run it as ``dry-run --fault`` runs it, resume it, check it.

The session runs in the worker (the faults are on the simulated clock, so it takes
what the CPU takes), except when it is to be killed or interrupted: then in a
forked child, which the fault kills with SIGKILL or interrupts with SIGINT, as a
process dies. A session that did not run its plan and can be resumed (killed,
interrupted, a full disk, a halt that failed, a device that did not come back) is
resumed once as ``trialrunner resume`` resumes a dry run, without faults; then the
checker reads what both runs left (``check.py``).

Exit codes are the CLI's: 0 the plan ran, 1 it did not (ended early, a session
error), 130 interrupted, -9 killed.
"""

from __future__ import annotations

import logging
import os
import signal
import time
from pathlib import Path
from typing import Any

from trialrunner.campaign.check import check_session
from trialrunner.campaign.draw import SessionSpec
from trialrunner.errors import SessionError
from trialrunner.sim.faults import Limits

log = logging.getLogger(__name__)
EXIT_OK, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_KILLED = 0, 1, 130, -9
_FORK = ("session kill", "session interrupt")


def session_folder(out: Path) -> Path | None:
    found = sorted(out.glob("*/*/session-*"))
    return found[0] if found else None


def completed(folder: Path) -> bool:
    try:
        text = (folder / "journal.jsonl").read_text(encoding="utf-8")
    except FileNotFoundError:
        return False
    return '"event":"session_end"' in text.replace(" ", "")


def exit_code(folder: Path | None) -> int:
    """The dry run's exit code for a session that returned: 0 iff it ran its plan."""
    return EXIT_OK if folder is not None and completed(folder) else EXIT_FAILED


def _run(spec: SessionSpec) -> int:
    from trialrunner.modes.dry_run import DryRunJob, run_participant

    job = DryRunJob(spec.protocol, spec.rig, spec.folder, spec.participant, spec.seed,
                    faults=spec.faults, journal_only=True)  # fmt: skip
    try:
        return exit_code(run_participant(job))
    except SessionError as exc:
        log.info("session %d: %s", spec.number, exc)
        return EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_INTERRUPTED


def _run_forked(spec: SessionSpec) -> int:
    pid = os.fork()
    if pid == 0:  # the child: run, and leave without running the parent's cleanup
        code = 1
        # Ctrl-C as at a terminal (a background job starts with SIGINT ignored, a Ray
        # worker with it blocked)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        try:
            code = _run(spec)
        finally:
            os._exit(code & 0xFF)
    _, status = os.waitpid(pid, 0)
    if os.WIFSIGNALED(status):
        return -os.WTERMSIG(status)
    code = os.WEXITSTATUS(status)
    return EXIT_INTERRUPTED if code == EXIT_INTERRUPTED else code


def _resume(folder: Path) -> int:
    from trialrunner.modes.dry_run import resume_dry_run
    from trialrunner.modes.faults import JournalOnlyStore
    from trialrunner.session.resume import open_for_resume

    try:
        return exit_code(resume_dry_run(open_for_resume(folder, JournalOnlyStore)))
    except SessionError as exc:
        log.info("resume of %s: %s", folder, exc)
        return EXIT_FAILED


def run_session(spec: SessionSpec, limits: Limits | None = None) -> dict[str, Any]:
    """Run, resume if need be, check; the result row (JSON-ready)."""
    t0 = time.process_time()
    fork = any(k in _FORK for k in spec.kinds())
    codes = [_run_forked(spec) if fork else _run(spec)]
    folder = session_folder(spec.folder)
    row: dict[str, Any] = {"number": spec.number, "participant": spec.participant,
                           "seed": spec.seed}  # fmt: skip
    if folder is None:
        row.update(error="no session folder was written", violations=["no_session: nothing ran"])
        return row
    if not completed(folder):
        codes.append(_resume(folder))
    check = check_session(folder, codes, limits)
    row.update(check.to_json())
    row["faults"] = list(spec.faults)
    row["folder"] = str(folder.relative_to(spec.out))
    row["repro"] = spec.repro()
    row["cpu_s"] = round(time.process_time() - t0, 3)
    return row
