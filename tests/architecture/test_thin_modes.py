"""Each mode stays a short recipe, and no mode builds a world of its own.

Issue 23: a mode is "a short module (tens of lines)" that fills in one
``SessionSpec``; what is not its recipe lives in the module that owns it (the rig's
kind in ``inputs/rig_kinds.py``, the world per rig kind in ``modes/worlds.py``, the
person at the terminal in ``session/person.py`` …). These checks keep the next mode
from drifting back: every recipe has fewer than ``MAX_CODE_LINES`` code lines (no
blank, comment or docstring lines: counted with ``ast`` and ``tokenize``), and the
simulated world is built (``sim_world``, ``loop_world``, ``SimWorld``) only by
``modes/worlds.py`` among the modules above the simulation.
"""

from __future__ import annotations

import ast
import io
import tokenize
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "trialrunner"
MAX_CODE_LINES = 100
RECIPES = (
    "modes/dry_run.py",
    "modes/emulated_rehearsal.py",
    "modes/robot_rehearsal.py",
    "modes/console.py",
    "modes/sweep.py",
)
WORLDS = "modes/worlds.py"
WORLD_BUILDERS = frozenset({"sim_world", "loop_world", "SimWorld"})
BUILDER_FUNCTIONS = frozenset({"sim_world", "loop_world"})  # ``SimWorld`` the type may be named
# the units above the simulation (docs/design.md, "Layers"): none builds a world but WORLDS
ABOVE_SIM = ("cli", "sweep", "campaign", "modes", "console", "session")


def code_lines(source: str) -> int:
    """Lines holding code: not blank, not only a comment, not part of a docstring."""
    docstrings: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        documented = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
        if isinstance(node, documented) and node.body:
            first = node.body[0]
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):  # fmt: skip
                assert first.end_lineno is not None
                docstrings.update(range(first.lineno, first.end_lineno + 1))
    layout = {tokenize.COMMENT, tokenize.NL, tokenize.NEWLINE, tokenize.INDENT,
              tokenize.DEDENT, tokenize.ENDMARKER}  # fmt: skip
    lines: set[int] = set()
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type not in layout:
            lines.update(n for n in range(tok.start[0], tok.end[0] + 1) if n not in docstrings)
    return len(lines)


def world_builders(source: str) -> list[str]:
    """``name (line N)`` for every call of a world builder, and every import of a
    builder function."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Call):
            f = node.func
            name = (
                f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else ""
            )
            if name in WORLD_BUILDERS:
                found.append(f"{name}() (line {node.lineno})")
        elif isinstance(node, ast.ImportFrom):
            found += [f"import {a.name} (line {node.lineno})" for a in node.names
                      if a.name in BUILDER_FUNCTIONS]  # fmt: skip
    return found


@pytest.mark.parametrize("recipe", RECIPES)
def test_every_mode_recipe_is_short(recipe: str) -> None:
    n = code_lines((PACKAGE / recipe).read_text(encoding="utf-8"))
    assert n < MAX_CODE_LINES, (
        f"{recipe} has {n} code lines: move what is not the recipe to the module that owns it"
    )


def test_no_mode_builds_a_world_of_its_own() -> None:
    offenders = {}
    for unit in ABOVE_SIM:
        for path in sorted((PACKAGE / unit).rglob("*.py")):
            rel = path.relative_to(PACKAGE).as_posix()
            found = world_builders(path.read_text(encoding="utf-8"))
            if rel != WORLDS and found:
                offenders[rel] = found
    assert offenders == {}, f"build the world in {WORLDS} (one function per rig kind)"
    assert world_builders((PACKAGE / WORLDS).read_text(encoding="utf-8")), "worlds moved?"


def test_the_checks_count_and_find_what_they_should() -> None:
    """The checkers themselves, on made-up sources."""
    source = '''"""A module docstring,
over two lines."""

import os  # a comment

# only a comment


def f(x: int) -> int:
    """Its docstring."""
    return (x +
            1)
'''
    assert code_lines(source) == 4  # import, def, and the return over two lines
    built = "from trialrunner.sim.scene import sim_world\nw = sim_world(1)\nv = loop.loop_world()\n"
    assert world_builders(built) == ["import sim_world (line 1)", "sim_world() (line 2)",
                                     "loop_world() (line 3)"]  # fmt: skip
    assert world_builders("world = worlds.simulated_rig(clock)\n") == []
    assert world_builders("from trialrunner.sim.world import SimWorld\nw = SimWorld()\n") == [
        "SimWorld() (line 2)"
    ]


if __name__ == "__main__":  # python -m tests.architecture.test_thin_modes [FILE | - ...]
    import sys

    for name in sys.argv[1:] or [f"trialrunner/{r}" for r in RECIPES]:  # from the repository
        text = sys.stdin.read() if name == "-" else Path(name).read_text(encoding="utf-8")
        print(code_lines(text), name)
