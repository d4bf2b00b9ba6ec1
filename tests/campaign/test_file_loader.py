"""Campaign and sweep files share one loader (``inputs/files.load_file``): the same
located errors, exit 2, nothing written, for each."""

from __future__ import annotations

from pathlib import Path

import pytest

from trialrunner.cli import main

REPO = Path(__file__).resolve().parents[2]
CASES = [  # (file text, what the error says, where)
    ("- a list\n", "is a mapping of fields", "1:1"),
    ("sessions: 3\n", "required field is missing: the first line of a {what}", "1:1"),
    ((REPO / "rigs/sim.yaml").read_text(encoding="utf-8"), "this is a rig file", "format:"),
    ("# a comment\nformat: trialrunner.{what}/9\n", "unknown format 'trialrunner.{what}/9'", "2:9"),
    ("format: trialrunner.{what}/1\nfoo: [1\n", "", "2:"),  # a YAML syntax error
]


@pytest.mark.parametrize("what", ["campaign", "sweep"])
@pytest.mark.parametrize(("text", "says", "where"), CASES)
def test_a_bad_file_is_located_exit_2_and_nothing_is_written(
    what: str, text: str, says: str, where: str, tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.format(what=what) if "{what}" in text else text, encoding="utf-8")
    out = tmp_path / "out"
    assert main([what, str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert f"{bad}:" in err and where in err, err
    assert says.format(what=what) in err, err
    assert not out.exists()
