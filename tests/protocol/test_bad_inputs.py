"""The malformed-input corpus (tests/protocol/bad/): every file gets its exact message.

Each case declares, on its first line, ``# expect: LINE:COL FIELD.PATH TEXT``: the
position and field path of the problem and text the message must contain. The real
CLI runs in-process; the test checks exit 2, that exact ``FILE:LINE:COL: path:``
prefix, no traceback, nothing on stdout and nothing written anywhere.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from trialrunner.cli import main

HERE = Path(__file__).resolve().parent
BAD = HERE / "bad"
REPO = HERE.parent.parent
EXPECT = re.compile(r"^# expect: (\d+):(\d+) (\S*) (.+)$")
PROBLEM_LINE = re.compile(r"^\S+?(:\d+:\d+)?: ")


def _cases() -> list[Path]:
    files = sorted(BAD.glob("*.yaml"))
    dirs = sorted(p for p in (BAD / "participants").iterdir() if p.is_dir())
    return files + dirs


def _expected_file(case: Path) -> Path:
    if case.is_file():
        return case
    marked = [p for p in sorted(case.iterdir()) if p.read_text().startswith("# expect:")]
    assert len(marked) == 1, f"{case}: exactly one file must declare # expect:"
    return marked[0]


def _argv(case: Path) -> list[str]:
    if case.is_dir():
        return ["participants", "check", str(case)]
    if case.name.startswith("rig-"):
        return ["protocol", "check", str(REPO / "protocols" / "smoke.yaml"), "--rig", str(case)]
    argv = ["protocol", "check", str(case)]
    rig = re.search(r"^# rig: (\S+)$", case.read_text(), re.MULTILINE)
    if rig:
        argv += ["--rig", str((case.parent / rig.group(1)).resolve())]
    return argv


def _snapshot(root: Path) -> dict[str, float]:
    return {str(p): p.stat().st_mtime for p in root.rglob("*")}


def test_corpus_is_large_enough() -> None:
    cases = _cases()
    assert len(cases) >= 25
    kinds = {("participant" if c.is_dir() else c.name.split("-")[0]) for c in cases}
    assert kinds == {"protocol", "participant", "rig"}


@pytest.mark.parametrize("case", _cases(), ids=lambda p: p.name.removesuffix(".yaml"))
def test_bad_input_is_reported_at_its_line(
    case: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    file = _expected_file(case)
    m = EXPECT.match(file.read_text().splitlines()[0])
    assert m, f"{file}: first line must be '# expect: LINE:COL PATH TEXT'"
    line, col, path, text = int(m[1]), int(m[2]), m[3], m[4].strip()
    where = f"{file}:{line}:{col}" if line else str(file)
    prefix = f"{where}: {path}: " if path else f"{where}: "

    monkeypatch.chdir(tmp_path)
    before = _snapshot(BAD)
    code = main(_argv(case))
    out, err = capsys.readouterr()

    assert code == 2
    assert "Traceback" not in err
    assert out == ""
    lines = err.splitlines()
    assert lines and all(PROBLEM_LINE.match(x) for x in lines), err
    hits = [x for x in lines if x.startswith(prefix)]
    assert hits, f"no problem at {prefix!r} in:\n{err}"
    assert any(text in x for x in hits), f"{text!r} not in:\n{err}"
    assert list(tmp_path.iterdir()) == []
    assert _snapshot(BAD) == before
