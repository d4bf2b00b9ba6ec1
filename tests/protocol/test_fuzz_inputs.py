"""Whatever a file holds, loading it ends in a model or in located problems, never a crash."""

from __future__ import annotations

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from trialrunner.errors import InputError
from trialrunner.inputs.loader import protocol_from_text
from trialrunner.inputs.yamlio import load_yaml

REPO = Path(__file__).resolve().parent.parent.parent
SMOKE = (REPO / "protocols" / "smoke.yaml").read_text()
LINES = SMOKE.splitlines(keepends=True)
YAMLISH = st.text(alphabet=st.sampled_from(list("ab:-[]{}&*!|>'\"#,.0123 \t\n")), max_size=80)


@settings(max_examples=300, deadline=None)
@given(YAMLISH)
def test_any_text_parses_or_is_a_located_problem(text: str) -> None:
    try:
        load_yaml(text, "f.yaml")
    except InputError as exc:
        assert exc.problems
        assert all(p.file == "f.yaml" and p.line >= 1 and p.col >= 1 for p in exc.problems)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    line=st.integers(0, len(LINES) - 1),
    cut=st.integers(0, 40),
    insert=st.sampled_from(["", ":", "  ", "- ", "x", "[", "]", "{", "'", "-1", ".nan", "\t"]),
)
def test_damaged_protocol_fails_with_located_problems(line: int, cut: int, insert: str) -> None:
    lines = list(LINES)
    lines[line] = lines[line][:cut] + insert + lines[line][cut + 1 :]
    try:
        protocol_from_text("".join(lines), "p.yaml")
    except InputError as exc:
        assert exc.problems
        for p in exc.problems:
            assert p.file == "p.yaml"
            assert 1 <= p.line <= len(lines) + 1 and p.col >= 1
            assert p.message
