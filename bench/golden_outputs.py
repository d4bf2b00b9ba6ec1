"""Golden outputs of the simulated session: record them on one commit, compare on another.

A speed change to the simulated session must not change a number. This records what
a dry run and a fault campaign leave, with the code on ``PYTHONPATH`` (run through
``python -m trialrunner``, so any checkout can be measured with this script):

- ``trialrunner dry-run protocols/smoke.yaml --participants 2`` with full recordings:
  every journal line, the session manifest (minus the checkout's path and git
  revision), the fault probe if any, and per MCAP file and topic a SHA-256 over every
  message's log time and payload, in file order; and ``trialrunner summarize --json``;
- ``trialrunner campaign campaigns/smoke-faults.yaml --sessions 20``: the table, every
  result row (minus ``cpu_s``), and every session's journal and fault probe;
- one participant of ``protocols/erickson2018-dressing.yaml`` (``--erickson``), the
  study ``bench/dry_run_speed.py`` times, recorded in full, the same way.

Wall-clock fields are left out (the simulated clock stamps journals, probes and
recordings; absolute paths are written relative to the checkout), and so is the
source line an ``/events`` entry names (it moves with every edit of the engine).

    PYTHONPATH=/path/to/base python bench/golden_outputs.py --write /tmp/golden.json
    PYTHONPATH=$PWD python bench/golden_outputs.py --compare /tmp/golden.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent.parent  # protocols, rigs and campaigns come from here


def _cli(args: list[str], cwd: Path) -> str:
    proc = subprocess.run(
        [sys.executable, "-m", "trialrunner", *args],
        cwd=cwd, capture_output=True, text=True, env=os.environ.copy(),
    )  # fmt: skip
    if proc.returncode not in (0, 1):
        sys.exit(f"trialrunner {' '.join(args)}: exit {proc.returncode}\n{proc.stderr}")
    return proc.stdout


def _code_root() -> str:
    proc = subprocess.run(
        [sys.executable, "-c", "import trialrunner, pathlib; "
         "print(pathlib.Path(trialrunner.__file__).resolve().parent.parent)"],
        capture_output=True, text=True, check=True, env=os.environ.copy(),
    )  # fmt: skip
    return proc.stdout.strip()


def _mcap_topics(path: Path) -> dict[str, str]:
    from trialrunner.recording.reader import read_messages

    hashes: dict[str, Any] = {}
    counts: dict[str, int] = {}
    for topic, t_ns, msg in read_messages(path, log_time_order=False):
        if topic == "/events":  # a log entry names its source line: not an output
            msg = {k: v for k, v in msg.items() if k != "line"}
        h = hashes.setdefault(topic, hashlib.sha256())
        h.update(f"{t_ns}:".encode())
        h.update(json.dumps(msg, sort_keys=True).encode())
        counts[topic] = counts.get(topic, 0) + 1
    return {t: f"{counts[t]} {h.hexdigest()[:20]}" for t, h in sorted(hashes.items())}


def _manifest(path: Path) -> dict[str, Any]:
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    data.pop("software", None)
    return {k: v for k, v in data.items() if not k.endswith("_path")}


def _sessions(root: Path) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for folder in sorted(p.parent for p in root.rglob("journal.jsonl")):
        rel = str(folder.relative_to(root))
        entry: dict[str, Any] = {
            "journal": folder.joinpath("journal.jsonl").read_text(encoding="utf-8").splitlines(),
            "manifest": _manifest(folder / "session.json"),
        }
        probe = folder / "fault-probe.jsonl"
        if probe.exists():
            entry["probe"] = probe.read_text(encoding="utf-8").splitlines()
        for f in sorted(folder.glob("*.mcap")):
            entry[f.name] = _mcap_topics(f)
        out[rel] = entry
    return out


def record(erickson: bool) -> dict[str, Any]:
    root = _code_root()
    golden: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        smoke, campaign = HERE / "protocols/smoke.yaml", HERE / "campaigns/smoke-faults.yaml"
        one = ["--workers", "1", "--out"]
        _cli(["dry-run", str(smoke), "--participants", "2", *one, str(t / "dry")], HERE)
        golden["dry_run"] = _sessions(t / "dry")
        golden["dry_run_summary"] = json.loads(_cli(["summarize", str(t / "dry"), "--json"], HERE))
        camp = ["campaign", str(campaign), "--out", str(t / "camp"), "--sessions", "20", "--json"]
        report = json.loads(_cli(camp, HERE))
        report.pop("wall_s", None)
        golden["campaign_report"] = report
        rows = []
        for line in (t / "camp/results.jsonl").read_text(encoding="utf-8").splitlines():
            row = json.loads(line)
            row.pop("cpu_s", None)
            rows.append(row)
        golden["campaign_rows"] = sorted(rows, key=lambda r: int(r["number"]))
        golden["campaign_sessions"] = _sessions(t / "camp")
        if erickson:
            study = HERE / "protocols/erickson2018-dressing.yaml"
            _cli(["dry-run", str(study), "--participants", "1", *one, str(t / "er")], HERE)
            golden["erickson"] = _sessions(t / "er")
    text = json.dumps(golden, sort_keys=True, default=str)
    for path in sorted({root, str(HERE)}, key=len, reverse=True):  # either checkout's
        text = text.replace(path, "<checkout>")
    result: dict[str, Any] = json.loads(text)
    return result


def _diff(a: Any, b: Any, where: str, out: list[str]) -> None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{where}/{k}: only in {'golden' if k in a else 'this run'}")
            else:
                _diff(a[k], b[k], f"{where}/{k}", out)
    elif isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _diff(x, y, f"{where}[{i}]", out)
    elif a != b:
        out.append(f"{where}: golden {json.dumps(a)[:200]} != this run {json.dumps(b)[:200]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write", type=Path, help="record the golden outputs here")
    group.add_argument("--compare", type=Path, help="compare this run with these")
    ap.add_argument("--erickson", action="store_true", help="also one erickson2018 participant")
    args = ap.parse_args()
    if args.compare is not None:
        golden = json.loads(args.compare.read_text(encoding="utf-8"))
        current = record(erickson="erickson" in golden)
        diffs: list[str] = []
        _diff(golden, current, "", diffs)
        sessions = len(current["dry_run"]) + len(current["campaign_sessions"])
        sessions += len(current.get("erickson", {}))
        if diffs:
            print(f"{len(diffs)} difference(s):")
            print("\n".join(diffs[:50]))
            sys.exit(1)
        print(f"identical: {sessions} session folders (journals, probes, manifests, "
              "MCAP payloads per topic), the summary, the campaign's table and rows")  # fmt: skip
        return
    golden = record(args.erickson)
    args.write.write_text(json.dumps(golden, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    print(f"wrote {args.write}")


if __name__ == "__main__":
    main()
