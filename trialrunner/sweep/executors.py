"""Where tasks run: local processes, or Ray's own task scheduling.

Both take the same ``Task`` values and yield ``(task, result or exception)`` as
tasks finish, in whatever order they finish; the runner orders the rows, so the
table does not depend on the executor or on timing.

- ``LocalExecutor(workers)``: one task at a time in this process when ``workers``
  is 1, else a ``ProcessPoolExecutor`` with that many processes. Interrupted (Ctrl-C,
  SIGTERM turned into an exception by the CLI, or the caller stopping early), it
  cancels the tasks not started and ends the worker processes at once: the sessions
  in flight are cancelled (``cancelled`` counts them), no worker is left running.
- ``RayExecutor(address, num_cpus)``: each task is a Ray task (``ray.remote``,
  one CPU each), collected with ``ray.wait``. ``address="local"`` starts a local
  Ray instance with ``num_cpus`` CPUs (and no dashboard) and shuts it down after;
  any other address joins that cluster (``ray.init(address=...)``), whose nodes
  need trialrunner installed (and, for ``record: full``, the output folder on a
  shared file system). Ray is the optional extra ``ray``, imported only here.
"""

from __future__ import annotations

import logging
import multiprocessing
import multiprocessing.process
import signal
from collections.abc import Generator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any, Protocol

from trialrunner.errors import InputError
from trialrunner.modes.sweep import Task, run_task

log = logging.getLogger(__name__)
Outcome = tuple[Task, dict[str, Any] | BaseException]


class Executor(Protocol):
    name: str

    def run(self, tasks: Sequence[Task]) -> Generator[Outcome, None, None]: ...


class LocalExecutor:
    def __init__(self, workers: int) -> None:
        self.workers = workers
        self.name = f"local processes ({workers})" if workers > 1 else "this process"
        self.cancelled = 0  # sessions in flight when the run was interrupted

    def run(self, tasks: Sequence[Task]) -> Generator[Outcome, None, None]:
        if not tasks:  # every point finished in an earlier run
            return
        if self.workers == 1:
            for task in tasks:
                yield task, _guarded(task)
            return
        before = set(multiprocessing.active_children())
        pool = ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)), initializer=_worker_signals
        )
        pending: dict[Future[dict[str, Any]], Task] = {}
        finished = False
        try:
            pending = {pool.submit(run_task, t): t for t in tasks}
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    task = pending.pop(future)
                    exc = future.exception()
                    yield task, exc if exc is not None else future.result()
            finished = True
        finally:
            if finished:
                pool.shutdown(wait=True)
            else:
                # Ctrl-C, SIGTERM or an early exit: cancel what has not started and end
                # the sessions in flight now (their points run again on a rerun) rather
                # than wait minutes for them and then discard them anyway.
                running = sum(1 for f in pending if f.running())
                pool.shutdown(wait=False, cancel_futures=True)
                workers = set(multiprocessing.active_children()) - before
                _end(workers)
                self.cancelled = running
                log.info("sweep interrupted: %d sessions in flight cancelled", running)


def _worker_signals() -> None:
    """In a worker: Ctrl-C reaches the whole process group, but only the parent acts on
    it (it ends the workers); SIGTERM keeps its default (end now)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _end(workers: set[multiprocessing.process.BaseProcess], grace_s: float = 2.0) -> None:
    """End worker processes: SIGTERM, then SIGKILL for any still alive after grace_s."""
    for w in workers:
        w.terminate()
    for w in workers:
        w.join(grace_s)
        if w.is_alive():
            w.kill()
            w.join(grace_s)


def _guarded(task: Task) -> dict[str, Any] | BaseException:
    try:
        return run_task(task)
    except Exception as exc:  # reported per point; the sweep goes on
        return exc


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InputError("--ray needs Ray: pip install -e '.[ray]'") from None
    return ray


class RayExecutor:
    def __init__(self, address: str, num_cpus: int) -> None:
        self.address, self.num_cpus = address, num_cpus
        self.ray = _ray()
        local = address == "local"
        self.name = f"Ray, local instance ({num_cpus} CPUs)" if local else f"Ray cluster {address}"

    def _init(self) -> bool:
        """Start or join Ray; True when this executor started it (and must stop it)."""
        ray = self.ray
        if ray.is_initialized():
            return False
        if self.address == "local":
            ray.init(address="local", num_cpus=self.num_cpus, include_dashboard=False,
                     log_to_driver=False, configure_logging=False)  # fmt: skip
        else:
            try:
                ray.init(address=self.address, log_to_driver=False, configure_logging=False)
            except (ConnectionError, ValueError, RuntimeError) as exc:
                raise InputError(f"--ray {self.address}: cannot join the cluster: {exc}") from None
        return True

    def run(self, tasks: Sequence[Task]) -> Generator[Outcome, None, None]:
        if not tasks:  # every point finished in an earlier run: no need to start Ray
            return
        ray = self.ray
        started = self._init()
        try:
            remote = ray.remote(num_cpus=1, max_retries=0)(run_task)
            pending: dict[Any, Task] = {}
            pending = {remote.remote(t): t for t in tasks}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    task = pending.pop(ref)
                    try:
                        yield task, ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        yield task, exc
        finally:
            for ref in pending:  # an early exit: do not leave work running on the cluster
                ray.cancel(ref)
            if started:
                ray.shutdown()
