"""What a newcomer reads is true (issue 29): every command's help describes it and each
of its options, and every command, flag and path the README names exists."""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

import pytest

from tests.analysis.sessionfix import Attempt, spec, write_session
from tests.test_cli_help import PARSERS, REPO
from trialrunner.analysis.summary import summarize_sessions
from trialrunner.cli import main
from trialrunner.cli.cmd_sensor import Printer
from trialrunner.engine.params import SensorModel
from trialrunner.inputs.protocol.model import SensorModelSpec
from trialrunner.types import CapacitanceFrame

README = (REPO / "README.md").read_text()


def _documented(action: argparse.Action) -> bool:
    return bool(action.help) and action.help != argparse.SUPPRESS


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_every_command_has_a_description_and_documents_each_option(name: str) -> None:
    parser = PARSERS[name]
    assert parser.description, f"{name}: no description"
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            helps = {a.dest: a.help for a in action._choices_actions}
            missing = [c for c in action.choices if not helps.get(c)]
            assert not missing, f"{name}: no summary for {missing}"
        elif action.help != argparse.SUPPRESS and not isinstance(action, argparse._HelpAction):
            what = action.option_strings or [action.dest]
            assert _documented(action), f"{name} {what}: no help text"


def _readme_commands() -> list[str]:
    """Every `trialrunner …` in backticks or in a shell block of the README."""
    found = re.findall(r"`(trialrunner [^`]+)`", README)
    for block in re.findall(r"```sh\n(.*?)```", README, re.S):
        for line in block.splitlines():
            line = line.split("#", 1)[0]
            m = re.search(r"(?:^|\s|/)(trialrunner [^&|]+)", line)
            if m:
                found.append(m.group(1))
    return found


def _parser_for(command: str) -> tuple[str, argparse.ArgumentParser]:
    words = command.split()
    best = "trialrunner"
    for n in range(2, len(words) + 1):
        candidate = " ".join(words[:n])
        if candidate in PARSERS:
            best = candidate
    return best, PARSERS[best]


def test_every_command_and_flag_the_readme_names_exists() -> None:
    commands = _readme_commands()
    assert len(commands) > 30  # the table, the examples, the prose
    for command in commands:
        name, parser = _parser_for(command)
        assert name != "trialrunner" or command.split()[1].startswith("-"), command
        options = {s for a in parser._actions for s in a.option_strings}
        for flag in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", command):
            assert flag in options, f"README: `{command}`: {name} has no {flag}"


def test_every_path_the_readme_names_exists() -> None:
    paths = set(re.findall(r"(?<![\w/.-])((?:protocols|rigs|docs|sweeps|bench|participants"
                           r"|tests)/[\w./*\[\]-]+)", README))  # fmt: skip
    assert len(paths) > 10

    def exists(p: str) -> bool:
        p = p.rstrip(".]")
        return bool(list(REPO.glob(p))) if any(c in p for c in "*[") else (REPO / p).exists()

    missing = sorted(p for p in paths if not exists(p))
    assert not missing, f"the README names paths that do not exist: {missing}"


def test_there_is_a_docs_index_naming_every_document() -> None:
    index = (REPO / "docs" / "README.md").read_text()
    for doc in sorted((REPO / "docs").glob("*.md")):
        if doc.name != "README.md":
            assert f"({doc.name})" in index, f"docs/README.md does not list {doc.name}"
    assert "docs/README.md" in README


def test_the_readme_command_table_lists_every_option() -> None:
    """A row names each option its command takes; a row ending in "…" (emulate, sensor
    stream) points at --help instead."""
    rows = re.findall(r"^\| `(trialrunner [^`]+)` \|", README, re.M)
    assert len(rows) > 15
    for row in rows:
        _, parser = _parser_for(row)
        if row.endswith("…"):
            continue
        skip = (argparse._HelpAction, argparse._VersionAction)
        options = [a.option_strings[0] for a in parser._actions
                   if a.option_strings and _documented(a) and not isinstance(a, skip)]  # fmt: skip
        missing = [o for o in options if o not in row]
        assert not missing, f"README row `{row}` leaves out {missing}"


def test_a_misspelled_simulation_constant_gets_a_did_you_mean(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(["dry-run", "protocols/smoke.yaml", "--out", str(tmp_path / "out"),
                 "--sim-constant", "garment.hang_fractio=0.8"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "did you mean garment.hang_fraction?" in err
    assert "manipulator." not in err  # not every name of every group
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_sensor_stream_marks_a_distance_past_the_sensing_range() -> None:
    model = SensorModel.from_spec(SensorModelSpec())
    printer = Printer(model, tare=False, as_json=False)
    n = model.baseline_samples
    for _ in range(n):
        printer.capacitance(CapacitanceFrame(t=0.0, raw_counts=600))
    far = printer.capacitance(CapacitanceFrame(t=1.0, raw_counts=628))  # ΔC −28: nothing near
    assert "out of sensing range" in far and f"> {model.range_m * 100:.0f} cm" in far
    near = printer.capacitance(CapacitanceFrame(t=2.0, raw_counts=560))
    assert "out of sensing range" not in near and " cm" in near
    as_json = Printer(model, tare=False, as_json=True)
    for _ in range(n):
        as_json.capacitance(CapacitanceFrame(t=0.0, raw_counts=600))
    assert (
        json.loads(as_json.capacitance(CapacitanceFrame(t=1.0, raw_counts=628)))["in_range"]
        is False
    )


def test_an_unended_session_is_listed_as_interrupted_and_an_ended_one_is_not(
    tmp_path: Path,
) -> None:
    torn = write_session(tmp_path / "a", "P01", [Attempt(spec(1))], complete=False)
    (session,) = summarize_sessions([torn])["sessions"]
    assert [e["kind"] for e in session["operator"]["ended_early"]] == ["interrupted"]
    done = write_session(tmp_path / "b", "P01", [Attempt(spec(1))])
    (session,) = summarize_sessions([done])["sessions"]
    assert session["operator"]["ended_early"] == []


def test_inspect_lists_every_recording_of_a_session_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = write_session(tmp_path / "s", "P01", [Attempt(spec(1))])
    shutil.copy(folder / "trial-001-a1.mcap", folder / "session-run1.mcap")
    main(["inspect", str(folder)])
    out = capsys.readouterr().out
    assert "files: 2" in out
    assert "session-run1.mcap" in out and "between attempts" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["protocols/smoke.yaml", "--protocol", "protocols/smoke.yaml"], "give the protocol once"),
        ([], "a PROTOCOL file is required"),
        (["protocols/smoke.yaml", "--participant", "P07"], "not a simulated participant"),
    ],
)
def test_emulate_session_takes_the_protocol_as_the_other_commands_do(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["emulate", "session", *argv]) == 2
    assert message in capsys.readouterr().err


def test_protocol_check_counts_steps_in_words() -> None:
    from trialrunner.cli.cmd_protocol import _plural

    assert (_plural(1, "step"), _plural(5, "step")) == ("1 step", "5 steps")
