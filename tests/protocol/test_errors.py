"""How a problem reads: FILE:LINE:COL: path: message, shortened when parts are unknown."""

from __future__ import annotations

from trialrunner.errors import InputError, Problem


def test_problem_formats() -> None:
    assert str(Problem("p.yaml", 12, 5, "blocks[1].id", "bad")) == "p.yaml:12:5: blocks[1].id: bad"
    assert str(Problem("p.yaml", 3, 1, "", "YAML syntax error")) == "p.yaml:3:1: YAML syntax error"
    assert str(Problem("p.yaml", 0, 0, "", "no such file")) == "p.yaml: no such file"
    assert str(InputError("--seed must be a number")) == "--seed must be a number"


def test_input_error_keeps_every_problem() -> None:
    problems = [Problem("a", 1, 1, "x", "m1"), Problem("b", 2, 2, "", "m2")]
    exc = InputError(problems)
    assert exc.problems == problems
    assert str(exc) == "a:1:1: x: m1\nb:2:2: m2"
