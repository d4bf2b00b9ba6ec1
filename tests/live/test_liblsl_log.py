"""liblsl's own log lines follow the command line: off the operator's screen by
default, on it with ``-v``, into ``--log-file`` with it; a lab's ``[log]`` decides."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

from .conftest import LSL_CONFIG

REPO = Path(__file__).resolve().parents[2]
LIBLSL_LINE = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d\.\d+ .*\b(INFO|WARN|ERR)\|", re.M)
SCRIPT = """
import sys
from pathlib import Path
from trialrunner.cli.logs import configure
from trialrunner.live.lsl_outlets import LslOutlets, StreamRates
configure(int(sys.argv[1]), Path(sys.argv[2]) if sys.argv[2] else None)
LslOutlets("trialrunner.logtest", StreamRates(100.0, 100.0)).close()
"""


def _open_outlets(tmp_path: Path, config: str, verbose: int, log_file: Path | None) -> str:
    cfg = tmp_path / "lsl_api.cfg"
    cfg.write_text(config, encoding="utf-8")
    env = {**os.environ, "LSLAPICFG": str(cfg), "PYTHONPATH": str(REPO)}
    args = [sys.executable, "-c", SCRIPT, str(verbose), str(log_file or "")]
    done = subprocess.run(args, env=env, cwd=tmp_path, capture_output=True, text=True,
                          timeout=60, check=True)  # fmt: skip
    return done.stderr


# the tests' loopback configuration without its [log] section: a lab file that says
# nothing about logging
NO_LOG = LSL_CONFIG.split("[log]")[0]


def test_by_default_liblsl_says_nothing_on_the_screen(tmp_path: Path) -> None:
    assert LIBLSL_LINE.search(_open_outlets(tmp_path, NO_LOG, 0, None)) is None


def test_verbose_shows_liblsl_s_info_lines(tmp_path: Path) -> None:
    assert LIBLSL_LINE.search(_open_outlets(tmp_path, NO_LOG, 1, None)) is not None


def test_a_log_file_gets_liblsl_s_lines(tmp_path: Path) -> None:
    log_file = tmp_path / "session.log"
    stderr = _open_outlets(tmp_path, NO_LOG, 0, log_file)
    assert LIBLSL_LINE.search(log_file.read_text(encoding="utf-8")) is not None
    # one line says where they went (loguru's own, as the file is added), no others
    on_screen = [line for line in stderr.splitlines() if LIBLSL_LINE.match(line)]
    assert all("Logging to" in line for line in on_screen), on_screen


def test_a_lab_file_with_its_own_log_section_decides(tmp_path: Path) -> None:
    stderr = _open_outlets(tmp_path, NO_LOG + "[log]\nlevel = 0\n", 0, None)
    assert LIBLSL_LINE.search(stderr) is not None  # the lab asked for info lines
