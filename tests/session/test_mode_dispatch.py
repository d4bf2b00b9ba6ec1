"""The manifest names the mode; resume dispatches on it, and infers it for sessions
recorded before the manifest had it (the flags those modes wrote)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.console.test_session_number import TWO_SESSIONS
from trialrunner.cli import main
from trialrunner.errors import InputError
from trialrunner.session.resume import mode_of
from trialrunner.session.spec import MODES

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    ("manifest", "mode"),
    [
        ({"dry_run": True, "sim_seed": 0}, "dry_run"),
        ({"dry_run": True, "sim_seed": 0, "sweep_point": 3}, "sweep"),
        ({"dry_run": True, "rehearsal": "emulated Touch Board …"}, "emulated_rehearsal"),
        (
            {"dry_run": True, "rehearsal": "robot-in-the-loop …", "robot_in_the_loop": True},
            "robot_rehearsal",
        ),
        ({"dry_run": False, "console": True}, "console"),
        ({"dry_run": False, "console": True, "robot_in_the_loop": True}, "console"),
        ({"dry_run": False}, "console"),  # a live session before the console flag
    ],
)
def test_old_manifests_have_their_mode_inferred(manifest: dict[str, object], mode: str) -> None:
    assert mode_of(manifest) == mode


@pytest.mark.parametrize("mode", MODES)
def test_the_recorded_mode_wins_over_the_flags(mode: str) -> None:
    assert mode_of({"mode": mode, "dry_run": False, "rehearsal": "x"}) == mode


def test_a_mode_this_version_does_not_know_is_refused() -> None:
    with pytest.raises(InputError, match="mode 'teleport' is not one of"):
        mode_of({"mode": "teleport"}, Path("s/session.json"))


@pytest.mark.parametrize("rig", ["rigs/emulated.yaml", "rigs/robot-in-the-loop.yaml"])
def test_a_rehearsal_refuses_a_session_the_protocol_does_not_have(
    tmp_path: Path, rig: str, capsys: pytest.CaptureFixture[str]
) -> None:
    """Both rehearsals plan any session of a multi-session protocol (``--session N``);
    one it does not have is bad input, before any device or folder."""
    protocol = tmp_path / "two.yaml"
    protocol.write_text(TWO_SESSIONS)
    out = tmp_path / "out"
    code = main(["emulate", "session", "--protocol", str(protocol), "--rig", str(REPO / rig),
                 "--out", str(out), "--session", "3"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "--session 3" in err and "2 session(s)" in err, err
    assert not any(out.rglob("session.json"))
