"""The ``trialrunner`` command line. Only this package (and the console UI) prints.

Each subcommand lives in its own module ``cli/cmd_<name>.py`` that defines
``register(subparsers)``; modules are discovered, so adding a command touches no
shared file. Exit codes: 0 success, 1 a run that failed (a fault, a refused
session), 2 bad input (a user's file or arguments; never with a traceback).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from trialrunner import __version__
from trialrunner.cli.logs import configure as configure_logging
from trialrunner.cli.logs import remove as remove_logging
from trialrunner.cli.output import guard_broken_pipe
from trialrunner.errors import InputError, SessionError, TrialrunnerError, report_input_error
from trialrunner.recording.store import SessionStoreError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2
log = logging.getLogger(__name__)


class _Parser(argparse.ArgumentParser):
    """Exit 2 on bad arguments; ``more_help`` (set on a parser) is appended to its
    help, computed only when help is shown."""

    more_help: Callable[[], str] | None = None

    def format_help(self) -> str:
        extra = self.more_help
        return super().format_help() + (extra() if extra is not None else "")

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        sys.stderr.write(f"{self.prog}: error: {message}\n")
        raise SystemExit(EXIT_BAD_INPUT)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="trialrunner",
        description="Run, record and summarize human-subject trials with an assistive robot.",
        epilog="Exit codes: 0 success, 1 a run that failed or was refused, 2 bad input.",
    )
    parser.add_argument("--version", action="version", version=f"trialrunner {__version__}")
    parser.add_argument(
        "-v", "--verbose", action="count", default=0,
        help="log more on stderr: -v every info message, -vv debug as well",
    )  # fmt: skip
    parser.add_argument(
        "--log-file", type=Path, metavar="PATH",
        help="also write the whole log (debug and up, with times) to PATH",
    )  # fmt: skip
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    package = importlib.import_module(__name__)
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if info.name.startswith("cmd_"):
            module = importlib.import_module(f"{__name__}.{info.name}")
            module.register(sub)
    return parser


def _run(parser: argparse.ArgumentParser, argv: Sequence[str] | None) -> int:
    args = parser.parse_args(argv)
    configure_logging(args.verbose, args.log_file)
    code: int = args.func(args)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        # the arguments are parsed inside the guard too: --help into a closed pipe is 141
        code: int = guard_broken_pipe(lambda: _run(parser, argv))
    except InputError as exc:
        report_input_error(exc)
        return EXIT_BAD_INPUT
    except SessionError as exc:
        sys.stderr.write(f"trialrunner: {exc}\n")
        return EXIT_FAILED
    except SessionStoreError as exc:  # passed the output check, then the disk refused
        sys.stderr.write(f"trialrunner: {exc}; nothing was recorded\n")
        return EXIT_FAILED
    except TrialrunnerError as exc:  # a device that did not open, an operation that failed
        log.debug("failed", exc_info=True)  # the traceback goes to --log-file only
        sys.stderr.write(f"trialrunner: {exc}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        sys.stderr.write("interrupted\n")
        return 130
    finally:
        remove_logging()  # the log file is closed; a caller's logging is as it was
    return code
