"""The shipped layout's user script, compiled and checked the way Foxglove treats it.

Foxglove compiles a user script with TypeScript and reads the default export's
return type to declare the output topic's schema; it refuses a union anywhere in
that type ("Unions are not allowed in return type", also what an optional field is)
and then runs nothing. ``js/check_user_script.js`` does the same with the TypeScript
compiler API. It runs where ``node`` and the ``typescript`` package are found:
``.ci/node/node_modules`` (``.ci/run`` installs it there: ``npm ci --prefix .ci/node``)
or a folder named by ``TRIALRUNNER_TS_NODE_MODULES``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path
from typing import Any

import pytest

REPO = Path(__file__).resolve().parents[2]
LAYOUT = REPO / "docs" / "foxglove-layout.json"
CHECKER = Path(__file__).resolve().parent / "js" / "check_user_script.js"
NODE_MODULES = Path(os.environ.get("TRIALRUNNER_TS_NODE_MODULES", REPO / ".ci/node/node_modules"))
NODE = shutil.which("node")

pytestmark = pytest.mark.skipif(
    NODE is None or not (NODE_MODULES / "typescript").is_dir(),
    reason="needs node and the typescript package (.ci/run installs them)",
)

# the script shipped before: a union in its output, so Foxglove ran none of it
UNION_SCRIPT = """
export const inputs = ["/ft", "/trial"];
export const output = "/studio_script/force";
type Output = { magnitude_n: number; limit_n: number | null; note?: string };
type Event = { topic: string; message: any };
let limit: number | null = null;
export default function script(event: Event): Output | undefined {
  return { magnitude_n: Math.hypot(event.message.fx, 0, 0), limit_n: limit };
}
"""


@pytest.fixture(scope="module")
def checked(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """The shipped script and the old one, checked in one compiler run."""
    layout = json.loads(LAYOUT.read_text(encoding="utf-8"))
    (node,) = layout["userNodes"].values()
    folder = tmp_path_factory.mktemp("scripts")
    sources = {"shipped": node["sourceCode"], "union": UNION_SCRIPT}
    for name, source in sources.items():
        (folder / f"{name}.ts").write_text(source, encoding="utf-8")
    assert NODE is not None
    done = subprocess.run(
        [NODE, str(CHECKER), *(str(folder / f"{name}.ts") for name in sources)],
        capture_output=True, text=True, timeout=120,
        env={**os.environ, "NODE_PATH": str(NODE_MODULES)},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    results = [json.loads(line) for line in done.stdout.splitlines()]
    return dict(zip(sources, results, strict=True))


def test_the_shipped_script_compiles_and_its_output_has_no_union(
    checked: dict[str, dict[str, Any]],
) -> None:
    result = checked["shipped"]
    assert result["diagnostics"] == []
    assert result["errors"] == []
    assert result["fields"] == {"magnitude_n": "number", "limit_n": "number"}


def test_the_check_refuses_a_union_and_an_optional_field(
    checked: dict[str, dict[str, Any]],
) -> None:
    result = checked["union"]
    assert any(e.startswith("limit_n: Unions are not allowed") for e in result["errors"])
    assert any(e.startswith("note: optional fields") for e in result["errors"])
