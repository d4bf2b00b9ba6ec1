"""``-v`` and ``--log-file``: the CLI configures logging; operator messages reach the screen."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest

from trialrunner.cli import main
from trialrunner.cli.logs import configure, remove

log = logging.getLogger("trialrunner.test")


@pytest.fixture(autouse=True)
def _restore() -> object:
    logger = logging.getLogger("trialrunner")
    level = logger.level
    yield None
    remove()
    logger.setLevel(level)


def test_the_screen_shows_warnings_and_operator_messages_only(
    capsys: pytest.CaptureFixture[str],
) -> None:
    configure(0)
    log.info("routine detail")
    log.info("robot connected", extra={"operator": True})
    log.warning("something odd")
    err = capsys.readouterr().err
    assert "routine detail" not in err
    assert "robot connected" in err and "something odd" in err


def test_verbose_shows_info_and_debug(capsys: pytest.CaptureFixture[str]) -> None:
    configure(1)
    log.info("routine detail")
    log.debug("fine detail")
    err = capsys.readouterr().err
    assert "routine detail" in err and "fine detail" not in err
    configure(2)
    log.debug("fine detail")
    assert "fine detail" in capsys.readouterr().err


def test_the_log_file_gets_everything(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "run.log"
    configure(0, path)
    log.debug("fine detail")
    log.info("routine detail")
    for handler in logging.getLogger("trialrunner").handlers:
        handler.flush()
    text = path.read_text()
    assert "fine detail" in text and "routine detail" in text
    assert "routine detail" not in capsys.readouterr().err


def test_a_log_file_that_cannot_be_written_is_bad_input(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    bad = tmp_path / "missing" / "run.log"
    code = main(["--log-file", str(bad), "participants", "list", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "--log-file" in err and "Traceback" not in err


def test_a_stopping_rule_that_ends_a_block_is_on_screen_and_in_the_log(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from tests.conformance.protocol import write_protocol

    protocol = write_protocol(tmp_path)
    path = tmp_path / "run.log"
    code = main(["--log-file", str(path), "dry-run", str(protocol), "--participant", "SIM01",
                 "--out", str(tmp_path / "out"), "--workers", "1", "--json"])  # fmt: skip
    assert code == 0
    err = capsys.readouterr().err
    assert "stopping rule" in err and "ends block" in err
    assert "stopping rule" in path.read_text()
