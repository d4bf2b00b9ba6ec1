"""Loading calibration sweeps: the lab's CSV files and the engine's recorded sweeps.

CSV (``tests/data/hrl-calibration/README.md``): columns ``delta_c_counts`` and
``dz_m`` (end-effector height relative to the contact point). As in the lab's own
fit (hrl-assistive calibration/captoprox.py), dz of the files loaded together is
shifted so that its pooled minimum is 0: the contact stop overshoots slightly, so
the lowest height seen is the arm's surface.

Recorded sweeps (MCAP, one calibration attempt): ``/capacitance`` frames give ΔC
(``delta_c``) and ``/ee_pose`` (``foxglove.PoseInFrame``) the plate height. The
``/trial`` start message carries the spec (kind ``calibration``) with
``sweep.contact_delta_c_counts``. Contact is the first frame whose ΔC exceeds that
threshold; the distance of each frame is ee z (linearly interpolated to the frame's
time) minus z at contact. Frames before the ee pose stream starts or after it ends
are dropped rather than extrapolated.

Session folders: the final attempt of each trial the manifest's plan marks
``calibration``; sweeps that did not complete are left out and listed.
"""

from __future__ import annotations

import csv
import os
import stat
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from trialrunner.analysis.calibration import FloatArray, Sweep
from trialrunner.analysis.read import Recording, load_recording
from trialrunner.analysis.sessions import final_attempts, find_sessions, read_session
from trialrunner.errors import InputError, Problem

CSV_COLUMNS = ("delta_c_counts", "dz_m")


def _read_csv_columns(path: Path) -> tuple[FloatArray, FloatArray]:
    with path.open(newline="", encoding="utf-8") as f:
        rows = csv.reader(f)
        header = next(rows, None)
        if header is None:
            raise InputError([Problem(str(path), 1, 1, "", "empty file, expected a CSV header")])
        missing = [c for c in CSV_COLUMNS if c not in header]
        if missing:
            raise InputError(
                [Problem(str(path), 1, 1, missing[0], f"missing column; have {', '.join(header)}")]
            )
        cols = [header.index(c) for c in CSV_COLUMNS]
        dc: list[float] = []
        dz: list[float] = []
        for line, row in enumerate(rows, start=2):
            if not row:
                continue
            for name, col, out in zip(CSV_COLUMNS, cols, (dc, dz), strict=True):
                out.append(_number(path, line, row, col, name))
    if len(dc) < 3:
        raise InputError([Problem(str(path), 1, 1, "", f"only {len(dc)} data rows")])
    return np.asarray(dc, dtype=np.float64), np.asarray(dz, dtype=np.float64)


def _number(path: Path, line: int, row: list[str], col: int, name: str) -> float:
    column = sum(len(c) + 1 for c in row[:col]) + 1
    if col >= len(row):
        raise InputError([Problem(str(path), line, column, name, "missing value")])
    try:
        value = float(row[col])
    except ValueError:
        raise InputError(
            [Problem(str(path), line, column, name, f"not a number: {row[col]!r}")]
        ) from None
    if not np.isfinite(value):
        raise InputError([Problem(str(path), line, column, name, f"not finite: {row[col]!r}")])
    return value


def load_csv_sweeps(paths: Sequence[Path], contact_delta_c_counts: float = 300.0) -> list[Sweep]:
    """The CSV sweeps, dz shifted together so that the pooled minimum is 0."""
    raw = [(p, *_read_csv_columns(p)) for p in paths]
    if not raw:
        return []
    floor = min(float(dz.min()) for _, _, dz in raw)
    return [
        Sweep(
            source=p.name,
            group=p.stem,
            delta_c=dc,
            distance_m=dz - floor,
            contact_delta_c_counts=contact_delta_c_counts,
        )
        for p, dc, dz in raw
    ]


def _participant(rec: Recording) -> str:
    if "id" in rec.metadata.get("participant", {}):
        return rec.metadata["participant"]["id"]
    # Session layout <out>/<study>/<participant>/<session>/<file>.
    return rec.path.parent.parent.name


def _spec(rec: Recording) -> dict[str, object]:
    for _, msg in rec.messages("/trial"):
        spec = msg.get("spec")
        if msg.get("marker") == "start" and isinstance(spec, dict):
            return spec
    raise InputError([Problem(str(rec.path), 0, 0, "/trial", "no trial start message")])


def load_recorded_sweep(path: Path) -> Sweep:
    """One recorded calibration attempt as a sweep (distance from the contact height)."""
    rec = load_recording(path, topics=("/trial", "/capacitance", "/ee_pose"))
    spec = _spec(rec)
    if spec.get("kind") != "calibration":
        raise InputError(
            [
                Problem(
                    str(path),
                    0,
                    0,
                    "/trial.spec.kind",
                    f"not a calibration sweep: {spec.get('kind')!r}",
                )
            ]
        )
    end = next((m for _, m in rec.messages("/trial") if m.get("marker") == "end"), None)
    if end is not None and end.get("outcome") not in (None, "completed"):
        why = f"outcome {end.get('outcome')}, stop reason {end.get('stop_reason')}"
        raise InputError(
            [Problem(str(path), 0, 0, "/trial", f"the sweep did not complete ({why})")]
        )
    sweep = spec.get("sweep")
    threshold = float(sweep["contact_delta_c_counts"]) if isinstance(sweep, dict) else 300.0
    cap = sorted(rec.messages("/capacitance"), key=lambda m: m[0])
    pose = sorted(rec.messages("/ee_pose"), key=lambda m: m[0])
    if len(cap) < 3 or len(pose) < 2:
        raise InputError(
            [Problem(str(path), 0, 0, "", "too few /capacitance or /ee_pose messages")]
        )
    t_cap = np.array([t for t, _ in cap], dtype=np.float64)
    # ΔC is null until the baseline is taken: those frames carry no distance information.
    dc = np.array(
        [np.nan if m.get("delta_c") is None else m["delta_c"] for _, m in cap], dtype=np.float64
    )
    t_pose = np.array([t for t, _ in pose], dtype=np.float64)
    z_pose = np.array([float(m["pose"]["position"]["z"]) for _, m in pose], dtype=np.float64)
    inside = (t_cap >= t_pose[0]) & (t_cap <= t_pose[-1]) & np.isfinite(dc)
    t_cap, dc = t_cap[inside], dc[inside]
    z = np.interp(t_cap, t_pose, z_pose)
    touching = np.flatnonzero(dc > threshold)
    if touching.size == 0:
        raise InputError(
            [
                Problem(
                    str(path),
                    0,
                    0,
                    "/capacitance",
                    f"ΔC never exceeds the contact threshold {threshold:g}",
                )
            ]
        )
    return Sweep(
        source=path.name,
        group=_participant(rec),
        delta_c=dc,
        distance_m=z - z[touching[0]],
        contact_delta_c_counts=threshold,
    )


def session_sweeps(folders: Sequence[Path]) -> tuple[list[Sweep], list[str]]:
    """The final attempt of every planned calibration trial in the sessions at or below
    ``folders`` (the manifest's plan says which), and the ones left out, with why."""
    sweeps: list[Sweep] = []
    skipped: list[str] = []
    for folder in find_sessions(list(folders)):
        session = read_session(folder)
        for index, _, path in final_attempts(session):
            if session.planned(index).get("kind") != "calibration":
                continue
            try:
                sweeps.append(load_recorded_sweep(path))
            except InputError as exc:
                where = f"{session.participant()}/{folder.name}/{path.name}"
                skipped.append(f"{where}: {exc.problems[0].message}")
    return sweeps, skipped


def _not_a_file(path: Path) -> str | None:
    """Why ``path`` is not a sweep file that can be read, or None (never opens it)."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return "no such file"
    except OSError as exc:  # ELOOP: a symlink loop
        return f"cannot be read ({exc.strerror}); give a .csv sweep or a .mcap recording"
    if not stat.S_ISREG(info.st_mode):
        return "is not a regular file (a device, FIFO or socket); give a .csv sweep or a .mcap "\
            "recording"  # fmt: skip
    return None


def load_sweeps(paths: Sequence[Path]) -> tuple[list[Sweep], list[str]]:
    """CSV and MCAP sweeps, and session folders' recorded sweeps (with those left out);
    the CSV ones share one dz shift (the lab's procedure)."""
    folders = [p for p in paths if p.is_dir()]
    from_sessions, skipped = session_sweeps(folders) if folders else ([], [])
    if folders and not from_sessions:
        raise InputError(
            [
                Problem(str(p), 0, 0, "", "no completed calibration sweep in these sessions")
                for p in folders
            ]
        )
    paths = [p for p in paths if not p.is_dir()]
    unreadable = [(p, why) for p in paths if (why := _not_a_file(p)) is not None]
    if unreadable:
        raise InputError([Problem(str(p), 0, 0, "", why) for p, why in unreadable])
    csvs = [p for p in paths if p.suffix.lower() == ".csv"]
    mcaps = [p for p in paths if p.suffix.lower() == ".mcap"]
    other = [p for p in paths if p not in csvs and p not in mcaps]
    if other:
        raise InputError(
            [Problem(str(p), 0, 0, "", "expected a .csv sweep or a .mcap recording") for p in other]
        )
    return load_csv_sweeps(csvs) + [load_recorded_sweep(p) for p in mcaps] + from_sessions, skipped
