"""Sweep robustness and reporting: the axis shorthand, interrupts that leave no worker
behind, demos counted as demos (common random numbers per stream:
tests/sim/test_sim_behaviour.py)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from trialrunner.errors import InputError
from trialrunner.modes.sweep import Task, run_task
from trialrunner.sweep.model import load_sweep
from trialrunner.sweep.report import axis_cells
from trialrunner.sweep.runner import prepare

from .conftest import DATA, RIG, sweep_text, write


def test_the_axis_shorthand_is_a_values_axis(tmp_path: Path) -> None:
    text = sweep_text("controller.kp: [0.1, 0.3]", "sim.sensing.noise_counts: [0.5, 1.0]")
    sweep = write(tmp_path / "s.yaml", text)
    axes = load_sweep(sweep).sweep.axes
    assert (axes[0].protocol, axes[0].values) == ("controller.kp", [0.1, 0.3])
    assert (axes[1].sim, axes[1].values) == ("sensing.noise_counts", [0.5, 1.0])
    bad = write(tmp_path / "b.yaml", sweep_text("controller.kp: 0.3"))
    with pytest.raises(InputError) as exc:
        load_sweep(bad)
    assert "the shorthand is '- FIELD.PATH: [level, ...]'" in str(exc.value)
    assert f"{bad}:" in str(exc.value)  # located in the file


def test_demos_have_their_own_success_and_tracking() -> None:
    base = {"point": 1, "final": True, "recorded": True, "method": "capacitive",
            "law": "capacitive_pd", "peak_force_n": 2.0, "stop_reason": "completed",
            "contact_count": 0, "replicate": 1, "x": 1}  # fmt: skip
    rows = [
        {**base, "participant": "SIM01", "kind": "trial", "success": True,
         "tracking_error_mean_cm": 0.4},
        {**base, "participant": "SIM01", "kind": "demo", "success": False,
         "tracking_error_mean_cm": 1.0, "outcome": "caught"},
    ]  # fmt: skip
    (cell,) = axis_cells(rows, "x")
    assert (cell.k, cell.n, cell.demo_k, cell.demo_n) == (1, 1, 0, 1)
    assert cell.tracking is not None and cell.tracking[0] == pytest.approx(0.4)
    assert cell.demo_tracking is not None and cell.demo_tracking[0] == pytest.approx(1.0)


def _children(pid: int) -> set[int]:
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out |= {int(c) for c in text}
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="reads /proc (Linux)")
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupted_sweep_cancels_its_sessions_and_leaves_no_worker(
    tmp_path: Path, sig: signal.Signals, code: int
) -> None:
    """Two worker processes; the signal goes to the sweep only (as from kill)."""
    sweep = write(tmp_path / "s.yaml", sweep_text("controller.kp: [0.1, 0.2, 0.3, 0.4]"))
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "2"]
    script = f"import sys; from trialrunner.cli import main; sys.exit(main({argv!r}))"
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env={**os.environ})  # fmt: skip
    workers: set[int] = set()
    try:
        deadline = time.monotonic() + 120
        while len(workers) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
            workers |= _children(proc.pid)
            time.sleep(0.05)
        time.sleep(1.0)  # sessions are in flight now
        sent = time.monotonic()
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
        took = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == code, err
    found = re.search(r"(\d+) session\(s\) in flight were cancelled, not waited for", err)
    assert found is not None and int(found.group(1)) >= 1, err
    assert took < 10
    time.sleep(0.2)
    assert workers and not [w for w in workers if _alive(w)]


def test_sigterm_stops_a_sweep_running_in_its_own_process(tmp_path: Path) -> None:
    """With one worker the session runs in the sweep's process: SIGTERM must not be
    swallowed by the session's own error handling."""
    sweep = write(tmp_path / "s.yaml", sweep_text("controller.kp: [0.1, 0.2, 0.3, 0.4]"))
    out = tmp_path / "out"
    argv = ["sweep", str(sweep), "--out", str(out), "--workers", "1"]
    script = f"import sys; from trialrunner.cli import main; sys.exit(main({argv!r}))"
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while not (out / "sweep.json").exists() and time.monotonic() < deadline:
            assert proc.poll() is None
            time.sleep(0.05)
        time.sleep(1.0)  # the first session is running
        assert proc.poll() is None
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 143, err
    assert "sweep interrupted" in err


def test_a_wrong_answer_and_a_drop_out_reach_the_sweeps_rows() -> None:
    point = prepare(load_sweep(DATA / "tiny-sweep.yaml")).points[0]

    def task(**sim: float) -> Task:
        return Task(point.index, 1, 3, point.protocol.text, str(point.protocol.path),
                    RIG.read_text(), str(RIG), sim=tuple(sim.items()))  # fmt: skip

    gone = run_task(task(**{"behaviour.p_dropout_per_trial": 1.0}))
    assert gone["attempts"] == [] and gone["dropped_out_before"] == 1
    truth = run_task(task())
    wrong = run_task(task(**{"behaviour.p_operator_wrong": 1.0}))
    assert truth["dropped_out_before"] is None
    pairs = [(a["outcome"], b["outcome"]) for a, b in zip(truth["attempts"], wrong["attempts"],
                                                            strict=True)]  # fmt: skip
    assert pairs and all(t != w for t, w in pairs)
