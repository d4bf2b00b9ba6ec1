"""Running a campaign: draw, run on local processes or Ray, keep every result, resume.

Results are appended to ``<out>/results.jsonl`` as sessions finish (one line each,
flushed); a campaign started again with the same file and ``--out`` skips every
session already there and runs the rest (a session cut off mid-run leaves no line
and its folder is run again from scratch). ``<out>/campaign.yaml`` keeps the
campaign file it ran; a different campaign into the same folder is refused.
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from trialrunner.campaign.check import limits_from
from trialrunner.campaign.draw import SessionSpec, draw_session
from trialrunner.campaign.model import Campaign
from trialrunner.campaign.session import run_session
from trialrunner.errors import InputError, SessionError
from trialrunner.sim.faults import Limits

log = logging.getLogger(__name__)
RESULTS = "results.jsonl"
COPY = "campaign.yaml"


def _limits(c: Campaign) -> Limits:
    """The windows' inputs, from the campaign's rig and protocol (read once)."""
    from trialrunner.inputs.loader import load_protocol, load_rig

    return limits_from(load_rig(c.rig).rig, load_protocol(c.protocol).protocol)


def _task(spec: SessionSpec, limits: Limits) -> dict[str, Any]:
    if spec.folder.exists():  # cut off in an earlier run: start it again from scratch
        shutil.rmtree(spec.folder)
    try:
        return run_session(spec, limits)
    except Exception as exc:  # a crash of the software under test is a finding
        return {"number": spec.number, "faults": list(spec.faults), "repro": spec.repro(),
                "error": repr(exc), "violations": [f"crash: {exc!r}"]}  # fmt: skip


def done_numbers(out: Path) -> set[int]:
    path = out / RESULTS
    if not path.exists():
        return set()
    done = set()
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            done.add(int(json.loads(line)["number"]))
        except (ValueError, KeyError):
            continue  # a torn last line: that session runs again
    return done


def read_results(out: Path) -> list[dict[str, Any]]:
    rows = []
    for line in (out / RESULTS).read_text(encoding="utf-8").splitlines():
        try:
            rows.append(json.loads(line))
        except ValueError:
            continue
    return sorted(rows, key=lambda r: int(r["number"]))


Outcome = tuple[SessionSpec, dict[str, Any]]


def run_local(specs: Sequence[SessionSpec], limits: Limits, workers: int) -> Iterator[Outcome]:
    if workers == 1:
        for s in specs:
            yield s, _task(s, limits)
        return
    pool = ProcessPoolExecutor(max_workers=min(workers, len(specs)))
    try:
        pending: dict[Future[dict[str, Any]], SessionSpec] = {
            pool.submit(_task, s, limits): s for s in specs
        }
        # as_completed waits on each future once; a wait() per result walks all that
        # are pending (a thousand), in the process the workers share the cores with
        for future in as_completed(pending):
            yield pending.pop(future), future.result()
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_ray(
    specs: Sequence[SessionSpec], limits: Limits, address: str, cpus: int
) -> Iterator[Outcome]:
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs Ray: pip install -e '.[ray]'") from None
    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(address="local", num_cpus=cpus, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)  # fmt: skip
        else:
            try:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise InputError(f"--ray {address}: cannot join the cluster: {exc}") from None
    pending: dict[Any, SessionSpec] = {}
    lost: list[int] = []
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_task)
        pending = {remote.remote(s, limits): s for s in specs}
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                spec = pending.pop(ref)
                try:
                    yield spec, ray.get(ref)
                except ray.exceptions.RayError as exc:  # Ray's failure, not the session's:
                    log.warning("session %d not run: %r", spec.number, exc)  # run it again
                    lost.append(spec.number)
    finally:
        for ref in pending:
            ray.cancel(ref)
        if started:
            ray.shutdown()
    if lost:
        raise SessionError(
            f"Ray lost {len(lost)} session(s) (e.g. {lost[0]}); the others are kept: run the "
            "same command again to run the rest"
        )


def run_campaign(
    campaign: Campaign,
    text: str,
    out: Path,
    *,
    workers: int = 1,
    ray: str | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict[str, Any]]:
    """Run what is left of ``campaign`` into ``out``; every result row, in order."""
    out.mkdir(parents=True, exist_ok=True)
    copy = out / COPY
    if copy.exists() and copy.read_text(encoding="utf-8") != text:
        raise InputError(f"{out} holds another campaign ({copy}); use a new --out")
    copy.write_text(text, encoding="utf-8")
    out = out.resolve()
    limits = _limits(campaign)
    done = done_numbers(out)
    specs = [draw_session(campaign, n, out) for n in range(1, campaign.sessions + 1)
             if n not in done]  # fmt: skip
    outcomes = run_ray(specs, limits, ray, workers) if ray else run_local(specs, limits, workers)
    finished = len(done)
    with open(out / RESULTS, "a", encoding="utf-8") as f:
        for _, row in outcomes:
            f.write(json.dumps(row, allow_nan=False, default=str) + "\n")
            f.flush()
            finished += 1
            if progress is not None:
                progress(finished, campaign.sessions)
    return read_results(out)
