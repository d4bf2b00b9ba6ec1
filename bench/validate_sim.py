"""Validate the simulated rig against Erickson et al. 2018, side by side, and its sensitivity.

Runs the paper's study (``protocols/erickson2018-dressing.yaml``) for simulated
participants through the real engine, safety monitor and simulated devices (the dry
run's assembly, ``runtime.build_runtime``), keeping each attempt's messages in memory
(the same messages a recording holds), and computes each of the paper's findings
from those messages; the real calibration sweeps (``tests/data/hrl-calibration``) are
fitted with the tool's own fit and their residuals set against the simulated sweeps'.
Then the sensitivity: each constant of ``SENSITIVITY`` at 0.75 and 1.25 of its value
and the rig's lead-in at ``LEAD_INS_CM``, for 10 participants and every repetition of
the trials the setting acts on, with the same seeds, and 95 % bootstrap intervals over
participants. Writes ``docs/validation.md`` and its figures ``docs/validation-*.png``.

    python bench/validate_sim.py [--participants 10] [--seed 0] [--workers 2]
        [--sensitivity-participants 10] [--no-sensitivity] [--out docs]
        [--save-results JSON] [--reuse-study JSON] [--from-results JSON]

The run time of every part is printed and written into the document.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from trialrunner.analysis.calibration import (
    DEFAULT_SELECTION,
    LAB_SELECTION,
    Fit,
    Sweep,
    fit_sweeps,
    generalization,
)
from trialrunner.analysis.sweeps import load_csv_sweeps
from trialrunner.clock import SimClock
from trialrunner.inputs.loader import load_protocol, load_rig
from trialrunner.inputs.protocol.plan import PlannedTrial, plan_session
from trialrunner.recording.base import MemoryRecorder
from trialrunner.session.assembly import build_runtime
from trialrunner.sim.behaviour import FallibleOperator
from trialrunner.sim.constants import (
    DEFAULT,
    ConstantInfo,
    SimConstantError,
    constants,
)
from trialrunner.sim.devices import SimContext
from trialrunner.sim.scene import SimScene, sim_world
from trialrunner.sim.seeds import derive_seed, sim_participant

REPO = Path(__file__).resolve().parent.parent
PROTOCOL = REPO / "protocols/erickson2018-dressing.yaml"
RIG = REPO / "rigs/sim.yaml"
CM = 0.01
HEIGHTS = (5, 10, 15, 20)
METHODS = ("open_loop", "capacitive")
DEMOS = ("tilt", "long-sleeve", "cardigan")
BOOTSTRAP = 200  # participant resamples per sensitivity row
BUMP_WINDOW_S = 3.0  # the start bump is looked for in the first seconds of the pull
PROFILE_BINS = 20  # distance profile over the pull, in fractions of its length
REDUCED_LOCATIONS_CM = (0.0,)  # the calibration place in the sensitivity runs

# The paper's figures (Erickson et al. 2018), for the side-by-side table.
PAPER = {
    "ol_near": "all succeed (5 and 10 cm)",
    "ol_far_failed": "starts of 15 or 20 cm 'often led to the arm getting caught in the "
    "sleeve, or the arm missing the sleeve entirely'",
    "ol_15_caught": "no split by height (the split is the fitted model's)",
    "ol_20_missed": "no split by height (the split is the fitted model's)",
    "cap_success": "all succeed, every height",
    "band": "4-6 cm 'for most of a trial'",
    "bump_cm": "1.2 ± 0.5 cm",
    "track_cm": "~1.5 cm (tilt, long-sleeve)",
    "gown_contacts": "3 contacts, 2 of 10 people",
    "cardigan_contacts": "2 contacts",
    "calib_r2": "0.964 (10 people)",
    "calib_sd_cm": "< 0.2 cm",
}


FITTED_SPLIT = ("ol_15_caught", "ol_20_missed")  # shown, but the paper has no such split
SensRows = list[tuple[Any, dict[str, Any]]]
_ARGS = argparse.Namespace()  # the run's arguments, for the document's wording

# ---- running the study ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Job:
    number: int
    seed: int
    overrides: tuple[tuple[str, Any], ...] = ()
    reduced: bool = False  # the sensitivity study: no calibration unless ``calibrate``
    lead_in_cm: float | None = None  # the rig's workcell.lead_in_cm (None: rigs/sim.yaml's)
    calibrate: bool = True
    demos_kp: float | None = None  # only the demos, at this Kp (the tracking-gap check)
    only: tuple[str, ...] = ()  # sensitivity: only these trials ("open_loop", "capacitive", "demo")


@dataclass(slots=True)
class Row:
    """One attempt, reduced to what the findings need."""

    number: int
    kind: str
    method: str | None
    height: float
    condition: str
    outcome: str
    stop: str
    tracking_cm: float | None
    true_tracking_cm: float | None
    contacts: list[tuple[float, float]]  # (duration s, peak N)
    in_band: float | None  # share of post-settling estimates within 4-6 cm
    bump_cm: float | None  # open loop: dip below the start height early in the pull
    profile_cm: list[float | None] = field(default_factory=list)  # d estimate by progress
    dip_trace: list[tuple[float, float]] = field(default_factory=list)  # (t, z - z0) cm
    sweep: tuple[list[float], list[float]] | None = None  # (ΔC, distance m)


def _trials(job: Job) -> tuple[Any, list[PlannedTrial]]:
    loaded = load_protocol(PROTOCOL)
    sim = sim_participant(job.seed, job.number, _constants(job))
    plan = plan_session(
        loaded.protocol, sim.entry.id, job.number, derive_seed(job.seed, "plan", job.number)
    )
    trials = [t for t in plan.trials if t.kind != "practice"]
    if job.reduced:  # every repetition, the demos; calibration only where it is measured
        trials = [
            t
            for t in trials
            if t.kind in ("trial", "demo")
            or (job.calibrate and t.kind == "calibration" and t.location_cm in REDUCED_LOCATIONS_CM)
        ]
    if job.only:  # "calibration": every place of the sweep, as in the main study
        trials = [t for t in plan.trials if (t.kind == "demo" and "demo" in job.only)
                  or (t.kind == "trial" and t.method in job.only)
                  or (t.kind == "calibration" and "calibration" in job.only)]  # fmt: skip
    if job.demos_kp is not None:
        trials = [
            replace(t, controller=t.controller.model_copy(update={"kp": job.demos_kp}))
            for t in trials
            if t.kind == "demo"
        ]
    return loaded, trials


def _constants(job: Job) -> Any:
    return DEFAULT.with_overrides(dict(job.overrides))


def run_job(job: Job) -> list[Row]:
    """One simulated participant through the real engine; one row per attempt."""
    c = _constants(job)
    loaded, trials = _trials(job)
    rig = load_rig(RIG)
    if job.lead_in_cm is not None:
        wc = rig.rig.workcell.model_copy(update={"lead_in_cm": job.lead_in_cm})
        rig = replace(rig, rig=rig.rig.model_copy(update={"workcell": wc}))
    clock = SimClock()
    sim = sim_participant(job.seed, job.number, c)
    world = sim_world(clock, loaded, rig.rig.workcell, sim, job.seed, c)
    ctx = SimContext(clock, world)
    rows = []
    operator = FallibleOperator(job.seed, sim.entry.id, c.behaviour.p_operator_wrong)
    with build_runtime(loaded, rig, clock, SimScene(world, job.seed), operator, ctx) as rt:
        for trial in trials:
            rec = MemoryRecorder()
            if rt.monitor.stopped is not None:  # the simulated operator acknowledges
                rt.monitor.acknowledge(rt.monitor.stopped)
            result = rt.engine.run_attempt(trial, 1, sim.entry, rec)
            lead_in = rig.rig.workcell.lead_in_cm
            rows.append(_row(job, trial, result, rec, sim.entry.arm_length_cm, lead_in))
    return rows


def _row(
    job: Job, trial: PlannedTrial, result: Any, rec: MemoryRecorder, arm_cm: float,
    lead_in_cm: float,
) -> Row:  # fmt: skip
    ctrl = [(t, m) for t, m in rec.topic("/controller")]
    row = Row(
        number=job.number,
        kind=trial.kind,
        method=trial.method,
        height=trial.start_height_cm,
        condition=trial.condition,
        outcome=result.outcome,
        stop=str(result.stop_reason),
        tracking_cm=None
        if result.tracking_error_mean_m is None
        else result.tracking_error_mean_m / CM,
        true_tracking_cm=None,
        contacts=[(c.duration_s, c.peak_force_n) for c in result.contacts],
        in_band=None,
        bump_cm=None,
    )
    if trial.kind == "calibration":
        row.sweep = _sweep(rec, trial)
        return row
    if not ctrl:
        return row
    t0 = ctrl[0][0]
    settle = t0 + trial.controller.settling_s
    d_after = [
        m["d_measured_m"] for t, m in ctrl if t >= settle and m.get("d_measured_m") is not None
    ]
    if trial.method == "capacitive" and d_after:
        row.in_band = sum(4 * CM <= d <= 6 * CM for d in d_after) / len(d_after)
        x0 = ctrl[0][1]["x_m"]
        length = (lead_in_cm + arm_cm) * CM  # the rig's lead-in + the arm
        bins: list[list[float]] = [[] for _ in range(PROFILE_BINS)]
        for _, m in ctrl:
            d = m["d_measured_m"]
            if d is None:
                continue
            k = min(PROFILE_BINS - 1, int((m["x_m"] - x0) / length * PROFILE_BINS))
            bins[max(k, 0)].append(d / CM)
        row.profile_cm = [statistics.mean(b) if b else None for b in bins]
    truth = [
        (t, m["distance_m"]) for t, m in rec.topic("/sim/truth") if t >= settle and m is not None
    ]
    if trial.kind == "demo" and truth:
        d_des = trial.controller.d_desired_cm * CM
        row.true_tracking_cm = statistics.mean(abs(d - d_des) for _, d in truth) / CM
    if trial.method == "open_loop":
        poses = [(t, m["pose"]["position"]["z"]) for t, m in rec.topic("/ee_pose") if t >= t0]
        early = [(t, z) for t, z in poses if t <= t0 + BUMP_WINDOW_S]
        if early:
            z0 = early[0][1]
            row.bump_cm = (z0 - min(z for _, z in early)) / CM
            row.dip_trace = [(t - t0, (z - z0) / CM) for t, z in early[::5]]
    return row


def _sweep(rec: MemoryRecorder, trial: PlannedTrial) -> tuple[list[float], list[float]] | None:
    """ΔC against the plate's height above the contact point, as the paper measured it."""
    # delta_c is left out of the frames before the baseline is taken
    cap = [(t, m["delta_c"]) for t, m in rec.topic("/capacitance") if m.get("delta_c") is not None]
    pose = [(t, m["pose"]["position"]["z"]) for t, m in rec.topic("/ee_pose")]
    if len(cap) < 3 or len(pose) < 2 or trial.sweep is None:
        return None
    tc = np.array([t for t, _ in cap])
    dc = np.array([v for _, v in cap])
    tp = np.array([t for t, _ in pose])
    z = np.interp(tc, tp, np.array([v for _, v in pose]))
    inside = (tc >= tp[0]) & (tc <= tp[-1])
    dc, z = dc[inside], z[inside]
    touching = np.flatnonzero(dc > trial.sweep.contact_delta_c_counts)
    if touching.size == 0:
        return None
    return dc.tolist(), (z - z[touching[0]]).tolist()


def run_study(jobs: Sequence[Job], workers: int) -> list[Row]:
    if workers <= 1:
        return [r for j in jobs for r in run_job(j)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return [r for rows in pool.map(run_job, jobs) for r in rows]


# ---- the findings -----------------------------------------------------------------------


def _share(rows: Iterable[Row], outcome: str) -> float | None:
    rs = list(rows)
    return sum(r.outcome == outcome for r in rs) / len(rs) if rs else None


def _cell(rows: Sequence[Row], method: str, heights: Iterable[int]) -> list[Row]:
    hs = set(heights)
    return [r for r in rows if r.kind == "trial" and r.method == method and r.height in hs]


def _mean(xs: Iterable[float | None]) -> float | None:
    v = [x for x in xs if x is not None]
    return statistics.mean(v) if v else None


def _sd(xs: Iterable[float | None]) -> float | None:
    v = [x for x in xs if x is not None]
    return statistics.stdev(v) if len(v) > 1 else None


PAPER_MODEL = Fit(
    alpha_m=0.8438, beta_counts=4.681, r2=0.969, rmse_m=math.nan, n=0,
    delta_c_range_counts=(0.0, 0.0), distance_range_m=(0.0, 0.0), sources=("paper",),
)  # fmt: skip


def _as_sweep(number: int, sweep: tuple[list[float], list[float]]) -> Sweep:
    name = f"SIM{number:02d}"
    return Sweep(name, name, np.array(sweep[0]), np.array(sweep[1]))


def calibration(rows: Sequence[Row], lab: bool = False) -> tuple[float | None, float | None]:
    """(R², distance SD across participants in cm) of the paper's model on the sweeps."""
    sweeps = [
        _as_sweep(r.number, r.sweep)
        for r in rows
        if r.kind == "calibration" and r.sweep is not None
    ]
    if not sweeps:
        return None, None
    g = generalization(PAPER_MODEL, sweeps, LAB_SELECTION if lab else DEFAULT_SELECTION)
    sd = g.distance_sd_m / CM
    return g.r2_pooled, None if math.isnan(sd) else sd


def findings(rows: Sequence[Row], calib: bool = True) -> dict[str, float | None]:
    demos = [r for r in rows if r.kind == "demo"]
    gown = [r for r in demos if r.condition in ("tilt", "long-sleeve")]
    r2, sd = calibration(rows) if calib else (None, None)
    far = _cell(rows, "open_loop", (15, 20))
    return {
        "ol_near": _share(_cell(rows, "open_loop", (5, 10)), "success"),
        "ol_far_failed": None if not far else 1.0 - (_share(far, "success") or 0.0),
        "ol_15_caught": _share(_cell(rows, "open_loop", (15,)), "caught"),
        "ol_20_missed": _share(_cell(rows, "open_loop", (20,)), "missed"),
        "cap_success": _share(_cell(rows, "capacitive", HEIGHTS), "success"),
        "band": _median([r.in_band for r in rows if r.kind == "trial"]),
        "bump_cm": _mean(r.bump_cm for r in rows if r.kind == "trial"),
        "track_cm": _mean(r.tracking_cm for r in gown),
        "gown_contacts": _count(r for r in demos if r.condition == "tilt"),
        "cardigan_contacts": _count(r for r in demos if r.condition == "cardigan"),
        "calib_r2": r2,
        "calib_sd_cm": sd,
    }


def _count(rows: Iterable[Row]) -> float | None:
    """Contacts over these demos; None when there were none to count in."""
    rs = list(rows)
    return float(sum(len(r.contacts) for r in rs)) if rs else None


def _median(xs: Iterable[float | None]) -> float | None:
    v = [x for x in xs if x is not None]
    return statistics.median(v) if v else None


def matches(name: str, value: float | None, trials: int) -> bool | None:
    """Whether a finding's value agrees with the paper (None: not measurable)."""
    if value is None:
        return None
    per_trial = value / max(trials, 1)
    if name in FITTED_SPLIT:
        return None  # the paper states no such split: nothing to agree with
    checks = {
        "ol_near": value >= 0.9,
        "ol_far_failed": value >= 0.5,
        "cap_success": value >= 0.9,
        "band": value >= 0.5,
        "bump_cm": 0.7 <= value <= 1.7,
        "track_cm": 1.0 <= value <= 2.0,
        # the paper saw a few: 0.3 (gown) and 0.2 (cardigan) per demo trial
        "gown_contacts": 0 < per_trial <= 0.5,
        "cardigan_contacts": 0 < per_trial <= 0.5,
        "calib_r2": value >= 0.9,
        "calib_sd_cm": value < 0.2,
    }
    return checks[name]


# ---- sensitivity ------------------------------------------------------------------------


def _scaled(info: ConstantInfo, factor: float) -> Any:
    v = info.default
    if isinstance(v, bool | int):
        return None  # integer settings (decimals) are not scaled
    if isinstance(v, tuple):
        return [x * factor for x in v]
    return v * factor


LEAD_IN = "rig.workcell.lead_in_cm"
CALIB_BASE = "base, the calibration sweeps alone"  # the base of the calibration-only rows
_SUDDEN_ON = DEFAULT.behaviour.sudden_rate_per_min > 0.0
WITHDRAW = (
    "contact.withdraw_press_m",
    "contact.withdraw_speed_m_s",
    "contact.withdraw_clear_m",
    "contact.withdraw_max_m",
)
SUDDEN = (
    "behaviour.sudden_rate_per_min",
    "behaviour.sudden_amplitude_range_m",
    "behaviour.sudden_speed_range_m_s",
    "behaviour.sudden_hold_range_s",
    "behaviour.sudden_p_up",
)
# Every fitted constant, and every chosen (or assumed) one on the path of a finding, at
# ±25 %, each on the trials it acts on; the rig's lead-in too (below). In order of
# priority (a run stopped early keeps the rows before): the fitted ones first.
SENSITIVITY: dict[str, tuple[str, ...]] = {
    # fitted: the open-loop split (garment), the bump (sag), the calibration spread,
    # the demos' contacts (sudden movements)
    "garment.hang_fraction": ("open_loop",),
    "garment.top_below_plate_m": ("open_loop",),
    "garment.slide_top_m": ("open_loop",),
    "garment.slide_bottom_m": ("open_loop",),
    "manipulator.kappa0_s": ("open_loop",),
    "manipulator.sag_trial_sd": ("open_loop",),
    "population.alpha_sd": ("calibration",),
    "population.beta_sd": ("calibration",),
    # (the sudden movements and the withdrawal from a contact only when the sudden
    # movements are on: at a rate of 0 the demos make no contact to withdraw from)
    **(dict.fromkeys((*SUDDEN, *WITHDRAW), ("demo",)) if _SUDDEN_ON else {}),
    # chosen (or assumed) and on the path of a finding
    "population.tilt_speed_fraction_range": ("demo",),
    "motion.cruise_fraction_range": ("demo",),
    "manipulator.tau_s": ("demo",),
    "motion.ramp_s": ("demo",),
    "motion.pause_range_s": ("demo",),
    "motion.min_move_m": ("demo",),
    "motion.start_delay_range_s": ("demo",),
    "population.lift_fraction_range": ("demo",),
    LEAD_IN: ("capacitive",),  # the rig's, at LEAD_INS_CM rather than ±25 %
    "population.hand_breadth_m": ("open_loop",),
    "population.hold_sd_range_m": ("open_loop",),
}
# Not varied here: constants taken from the paper, the literature or the real sweeps
# (not fitted), display resolutions (integers), behaviours off by default (0 × 1.25 is
# 0), and the chosen constants listed in NOT_VARIED (why: the document says).
NOT_VARIED: dict[str, str] = {
    "population.p_left_handed": "recorded only; nothing simulated reads it",
    "population.fist_height_m": "the robot-frame height of the fist; every trial starts "
    "relative to the fist, so no finding depends on it",
    "population.fist_height_sd_m": "as fist_height_m",
    "population.fist_height_range_m": "as fist_height_m",
    "sensing.baseline_counts": "the raw reading with nothing near; ΔC is taken from the "
    "baseline, so no finding depends on it",
    "force_torque.bias_n": "tared out before every trial",
}
LEAD_INS_CM = (0.0, 2.0)  # rigs/sim.yaml ships 5 cm; run on the capacitive trials
SCOPE = {
    "calibration": "the calibration sweeps",
    "open_loop": "open-loop trials",
    "capacitive": "capacitive trials",
    "demo": "the three demos",
}


def sensitivity_jobs(
    numbers: Sequence[int], seed: int, base_given: bool = False
) -> tuple[list[Any], list[Job]]:
    """(row keys, jobs): the base and every SENSITIVITY constant at 0.75 and 1.25 of its
    value, and the rig's lead-in at LEAD_INS_CM. Each row runs every repetition of the
    trials the setting acts on (a motion constant moves only the demos' hands; the
    garment's hang and the fist's size only matter where nothing follows the arm)."""
    keys: list[Any] = [("base", 1.0)]
    jobs = [] if base_given else [Job(n, seed, (), True) for n in numbers]
    infos = {c.name: c for c in constants()}
    for name, only in SENSITIVITY.items():
        if only == ("calibration",) and CALIB_BASE not in [k[0] for k in keys]:
            # the sweeps alone read differently from the sweeps at the end of a whole
            # session (measured: R² 0.951, SD 0.144 cm alone, 0.958 and 0.112 cm at the
            # end of the session, seed 0): their own base
            keys.append((CALIB_BASE, 1.0))
            jobs += [Job(n, seed, (), True, only=only) for n in numbers]
        if name == LEAD_IN:
            for lead in LEAD_INS_CM:
                keys.append((LEAD_IN, lead))
                jobs += [Job(n, seed, (), True, lead_in_cm=lead, calibrate=False, only=only)
                         for n in numbers]  # fmt: skip
            continue
        info = infos[name]
        for factor in (0.75, 1.25):
            value = _scaled(info, factor)
            if value is None:
                continue
            try:
                DEFAULT.with_overrides({info.name: value})
            except SimConstantError:
                keys.append((info.name, factor, "out of range"))
                continue
            keys.append((info.name, factor))
            calib = "calibration" in only
            jobs += [Job(n, seed, ((info.name, value),), True, calibrate=calib, only=only)
                     for n in numbers]  # fmt: skip
    return keys, jobs


def scope_of(name: str) -> str:
    only = ("calibration",) if name == CALIB_BASE else SENSITIVITY.get(name, ())
    return ", ".join(SCOPE[o] for o in only) if only else "the whole study"


def bootstrap(
    rows: Sequence[Row], resamples: int, seed: int
) -> dict[str, tuple[float, float] | None]:
    """95 % percentile intervals of each finding (but the calibration's) over
    participants resampled with replacement: a participant's trials stay together."""
    by: dict[int, list[Row]] = {}
    for r in rows:
        by.setdefault(r.number, []).append(r)
    people = sorted(by)
    rng = np.random.default_rng(seed)
    draws: dict[str, list[float]] = {}
    for _ in range(resamples):
        pick = rng.choice(people, size=len(people), replace=True)
        f = findings([r for p in pick for r in by[int(p)]], calib=False)
        for k, v in f.items():
            if v is not None:
                draws.setdefault(k, []).append(v)
    out: dict[str, tuple[float, float] | None] = {}
    for k in PAPER:
        v = draws.get(k)
        out[k] = None if not v else (float(np.quantile(v, 0.025)), float(np.quantile(v, 0.975)))
    return out


# ---- the real calibration sweeps --------------------------------------------------------------

REAL = REPO / "tests/data/hrl-calibration"


@dataclass(frozen=True, slots=True)
class RealSweep:
    name: str
    location_m: float
    direction: str  # up | down
    alpha_m: float
    beta_counts: float
    rmse_pooled_cm: float  # the tool's pooled fit on this sweep
    bias_pooled_cm: float  # mean (fit - measured) distance: + the fit reads too far


def real_calibration() -> tuple[Fit, list[RealSweep], list[Sweep], dict[str, float]]:
    """The lab's twelve sweeps: the tool's own fit (``trialrunner calibrate``'s) pooled
    and per sweep, each sweep's misfit under the pooled fit, and how far each
    downward sweep reads below its upward one (hysteresis) at 2-8 cm."""
    paths = sorted(REAL.glob("sweep_x*_*.csv"))
    sweeps = load_csv_sweeps(paths)
    pooled = fit_sweeps(sweeps, DEFAULT_SELECTION)
    out = []
    for sw in sweeps:
        m = re.match(r"sweep_x([0-9.]+)m_(up|down)", sw.group)
        assert m is not None
        own = fit_sweeps([sw], DEFAULT_SELECTION)
        keep = DEFAULT_SELECTION.mask(sw)
        err = pooled.distance_m(sw.delta_c[keep]) - sw.distance_m[keep]
        out.append(RealSweep(sw.group, float(m.group(1)), m.group(2), own.alpha_m,
                             own.beta_counts, float(np.sqrt(np.mean(err**2))) / CM,
                             float(np.mean(err)) / CM))  # fmt: skip
    hysteresis: dict[str, float] = {}
    grid = np.linspace(0.02, 0.08, 13)
    for loc in sorted({r.location_m for r in out}):
        pair = {r.direction: sw for r, sw in zip(out, sweeps, strict=True) if r.location_m == loc}
        dc = {}
        for direction, sw in pair.items():
            order = np.argsort(sw.distance_m)
            dc[direction] = np.interp(grid, sw.distance_m[order], sw.delta_c[order])
        hysteresis[f"{loc:.1f}"] = float(np.median(1.0 - dc["down"] / dc["up"]))
    return pooled, out, sweeps, hysteresis


def sim_calibration_misfit(rows: Sequence[Row]) -> tuple[Fit | None, float | None]:
    """The same tool fit on the simulated sweeps, and their RMS misfit (cm)."""
    sweeps = [_as_sweep(r.number, r.sweep) for r in rows if r.kind == "calibration" and r.sweep]
    if not sweeps:
        return None, None
    fit = fit_sweeps(sweeps, DEFAULT_SELECTION)
    errs = []
    for sw in sweeps:
        keep = DEFAULT_SELECTION.mask(sw)
        errs.append(fit.distance_m(sw.delta_c[keep]) - sw.distance_m[keep])
    e = np.concatenate(errs)
    return fit, float(np.sqrt(np.mean(e**2))) / CM


# ---- figures and the document ---------------------------------------------------------------


def _figures(rows: Sequence[Row], out: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    # success by height x method
    fig, ax = plt.subplots(figsize=(6, 3.2))
    width = 0.38
    for i, method in enumerate(METHODS):
        vals = [_share(_cell(rows, method, (h,)), "success") or 0.0 for h in HEIGHTS]
        ax.bar([k + (i - 0.5) * width for k in range(4)], vals, width, label=f"sim {method}")
    ax.plot([0, 1], [1, 1], "kx", label="paper: open loop succeeded")
    ax.set_xticks(range(4), [f"{h} cm" for h in HEIGHTS])
    ax.set_ylabel("success share")
    ax.set_xlabel("start height above the fist")
    ax.legend(fontsize=7, loc="lower left")
    names.append(_save(fig, out, "validation-success.png"))
    # estimated distance along the pull, capacitive trials, by start height
    fig, ax = plt.subplots(figsize=(6, 3.2))
    xs = [(k + 0.5) / PROFILE_BINS for k in range(PROFILE_BINS)]
    for h in HEIGHTS:
        profs = [r.profile_cm for r in _cell(rows, "capacitive", (h,)) if r.profile_cm]
        mean = [_mean(p[k] for p in profs) for k in range(PROFILE_BINS)]
        sd = [_sd(p[k] for p in profs) or 0.0 for k in range(PROFILE_BINS)]
        m = np.array([np.nan if v is None else v for v in mean])
        ax.plot(xs, m, label=f"start {h} cm")
        ax.fill_between(xs, m - np.array(sd), m + np.array(sd), alpha=0.15)
    ax.axhspan(4, 6, color="grey", alpha=0.15, label="paper: 4-6 cm")
    ax.set_xlabel("progress along the pull (lead-in + arm)")
    ax.set_ylabel("estimated distance (cm)")
    ax.set_ylim(0, 20)
    ax.legend(fontsize=7)
    names.append(_save(fig, out, "validation-distance.png"))
    # the start bump of the open-loop pulls
    fig, ax = plt.subplots(figsize=(6, 3.2))
    for r in _cell(rows, "open_loop", HEIGHTS)[:60]:
        if r.dip_trace:
            ax.plot(*zip(*r.dip_trace, strict=True), color="C0", alpha=0.2, lw=0.8)
    ax.axhline(-1.2, color="k", ls="--", label="paper: 1.2 cm dip")
    ax.set_xlabel("time since the pull started (s)")
    ax.set_ylabel("end-effector z - start z (cm)")
    ax.legend(fontsize=7)
    names.append(_save(fig, out, "validation-bump.png"))
    # the real sweeps with the tool's own fit; residuals real vs simulated
    pooled, real, sweeps, _ = real_calibration()
    sim_fit, _ = sim_calibration_misfit(rows)
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 3.6))
    for info, sw in zip(real, sweeps, strict=True):
        keep = (sw.delta_c <= 300) & (sw.distance_m <= 0.15)
        colour = plt.get_cmap("viridis")(info.location_m / 0.5)
        ls = "-" if info.direction == "up" else "--"
        ax.plot(
            sw.delta_c[keep],
            sw.distance_m[keep] / CM,
            ls,
            color=colour,
            lw=0.8,
            label=f"real x{info.location_m:.1f} m" if info.direction == "up" else None,
        )
        sel = DEFAULT_SELECTION.mask(sw)
        err = pooled.distance_m(sw.delta_c[sel]) - sw.distance_m[sel]
        mid, mean, _ = _binned(sw.distance_m[sel], err)
        bx.plot(mid / CM, mean / CM, ls, color=colour, lw=1.2, marker=".", zorder=3)
    grid = np.linspace(0.5, 300, 300)
    ax.plot(
        grid,
        pooled.distance_m(grid) / CM,
        "r-",
        lw=2,
        label=f"tool's fit {pooled.alpha_cm:.1f}/(ΔC+{pooled.beta_counts:.2f})",
    )
    ax.plot(grid, PAPER_MODEL.distance_m(grid) / CM, "k:", label="paper: 84.38/(ΔC+4.681)")
    sim_d, sim_e = [], []
    for r in rows:
        if r.kind == "calibration" and r.sweep is not None and sim_fit is not None:
            sw = _as_sweep(r.number, r.sweep)
            sel = DEFAULT_SELECTION.mask(sw)
            sim_d.append(sw.distance_m[sel])
            sim_e.append(sim_fit.distance_m(sw.delta_c[sel]) - sw.distance_m[sel])
    if sim_d:
        mid, mean, sd = _binned(np.concatenate(sim_d), np.concatenate(sim_e))
        bx.fill_between(mid / CM, (mean - sd) / CM, (mean + sd) / CM, color="grey", alpha=0.3,
                        label="simulated, its own fit: mean ± SD")  # fmt: skip
        bx.plot(mid / CM, mean / CM, color="grey", lw=1)
    ax.set_xlabel("ΔC (counts)")
    ax.set_ylabel("height above contact (cm)")
    ax.set_ylim(0, 16)
    ax.set_title("real sweeps (solid up, dashed down)", fontsize=8)
    ax.legend(fontsize=6)
    bx.axhline(0, color="k", lw=0.5)
    bx.set_xlabel("height above contact (cm)")
    bx.set_ylabel("fit − measured distance (cm)")
    bx.set_title("residual of the fit by 1 cm bin: real (lines) vs simulated (band)", fontsize=8)
    bx.legend(fontsize=6)
    names.append(_save(fig, out, "validation-calibration.png"))
    return names


def _binned(d: np.ndarray, e: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and SD of residuals ``e`` in 1 cm bins of distance ``d`` (0-10 cm)."""
    edges = np.arange(0.0, 0.1001, 0.01)
    idx = np.digitize(d, edges) - 1
    keep = [k for k in range(len(edges) - 1) if np.any(idx == k)]
    mid = np.array([0.5 * (edges[k] + edges[k + 1]) for k in keep])
    mean = np.array([e[idx == k].mean() for k in keep])
    sd = np.array([e[idx == k].std() for k in keep])
    return mid, mean, sd


def _save(fig: Any, out: Path, name: str) -> str:
    fig.tight_layout()
    fig.savefig(out / name, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return name


def _fmt(v: float | None, digits: int = 2) -> str:
    return "n/a" if v is None else f"{v:.{digits}f}"


def _cells_md(rows: Sequence[Row]) -> list[str]:
    lines = [
        "| start height | open loop: success / caught / missed "
        "| capacitive: success / caught / missed |",
        "| --- | --- | --- |",
    ]
    for h in HEIGHTS:
        parts = []
        for method in METHODS:
            c = Counter(r.outcome for r in _cell(rows, method, (h,)))
            parts.append(f"{c['success']} / {c['caught']} / {c['missed']} of {c.total()}")
        lines.append(f"| {h} cm | {parts[0]} | {parts[1]} |")
    return lines


def _demo_md(rows: Sequence[Row]) -> list[str]:
    lines = ["| demo | trials | tracking error, estimate (cm) | vs ground truth (cm) | "
             "participants with contact | contacts | longest (s) | peak force (N) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]  # fmt: skip
    for cond in DEMOS:
        rs = [r for r in rows if r.kind == "demo" and r.condition == cond]
        cs = [c for r in rs for c in r.contacts]
        people = len({r.number for r in rs if r.contacts})
        lines.append(
            f"| {cond} | {len(rs)} | {_fmt(_mean(r.tracking_cm for r in rs))} ± "
            f"{_fmt(_sd(r.tracking_cm for r in rs))} | "
            f"{_fmt(_mean(r.true_tracking_cm for r in rs))} | {people} | {len(cs)} | "
            f"{_fmt(max((c[0] for c in cs), default=None))} | "
            f"{_fmt(max((c[1] for c in cs), default=None))} |"
        )
    return lines


def document(
    rows: Sequence[Row],
    sens: list[tuple[Any, dict[str, float | None]]] | None,
    timing: dict[str, float],
    args: argparse.Namespace,
    figures: list[str],
    extra: dict[str, Any] | None = None,
) -> str:
    extra = extra or {}
    f = findings(rows)
    trials_per_demo = {
        "gown_contacts": sum(1 for r in rows if r.kind == "demo" and r.condition == "tilt"),
        "cardigan_contacts": sum(1 for r in rows if r.kind == "demo" and r.condition == "cardigan"),
    }
    lab_r2, lab_sd = calibration(rows, lab=True)
    bumps = [r.bump_cm for r in rows if r.kind == "trial" and r.bump_cm is not None]
    shown = _shown_args()
    cmd = getattr(args, "command", None) or " ".join(["python bench/validate_sim.py", *shown])
    cmd = re.sub(r" --out \S+", "", cmd)  # where the document went is not part of the run
    out: list[str] = []
    out += [
        "# Validation of the simulated rig against the paper",
        "",
        "<!-- generated by bench/validate_sim.py; do not edit by hand -->",
        "",
        f"Generated by `{cmd}` ({args.participants} simulated participants, seed "
        f"{args.seed}, the full study of `protocols/erickson2018-dressing.yaml` without the "
        f"practice block; {timing['main']:.0f} s wall for the study"
        + (f", {timing['sensitivity']:.0f} s for the sensitivity runs" if sens else "")
        + f", {args.workers} worker processes on a shared 2-core machine, so the times are "
        "indicative). Every figure is computed from the messages the engine records "
        "(`/controller`, `/ee_pose`, `/capacitance`, `/sim/truth`) and the engine's "
        "attempt results, through the real engine, safety monitor and simulated devices.",
        "",
        "## Model card",
        "",
        "Every constant of the simulation is in `trialrunner/sim/constants.py` with its "
        "provenance (the table at the end lists them). What the simulation is, in short:",
        "",
        "**Fitted to the paper's outcomes** (reproducing them is *not* evidence for the sim):",
        "",
        "- The open-loop failures from high starts follow from the garment geometry "
        "`garment.hang_fraction`, `garment.top_below_plate_m`, `garment.slide_top_m` and "
        "`garment.slide_bottom_m`, chosen so that the paper's geometry works out. The paper "
        'says starts of 15 or 20 cm "often led to the arm getting caught in the sleeve, '
        'or the arm missing the sleeve entirely": it gives no split by height. The split '
        "below (caught from 15 cm, missed from 20 cm) is the fitted model's, not the "
        "paper's. " + _movers_sentence(sens, ("ol_near", "ol_far_failed"), "It"),
        "- The start bump (1.2 ± 0.5 cm) is the sag model's gain `manipulator.kappa0_s` "
        "and its trial-to-trial spread `manipulator.sag_trial_sd`, fitted to exactly that.",
        "- Calibration consistency across people (R², distance SD) follows from the "
        "between-person spread of the coupling, `population.alpha_sd` and "
        "`population.beta_sd`, fitted to the paper's 'SD < 0.2 cm' (so this finding is "
        "a fit, not a prediction).",
        *_sudden_fitted(sens),
        "- The tilt demos' hand speed (the protocol's `max_speed_cm_s: 5`) was derived "
        "from the paper's ~1.5 cm tracking error and the PD loop's lag (about speed/3), "
        "so the tracking error is a consequence of that choice, not an independent "
        "prediction (and it still comes out low: below).",
        "",
        "**Predicted** (no constant was tuned for them): that capacitive control "
        "succeeds from every height, the estimated-distance band during capacitive "
        "control, "
        + ("and " if _sudden_on() else "")
        + "the tracking error's dependence on clothing and garment"
        + ("" if _sudden_on() else ", and the demos' contacts (none: see *Assumed*)")
        + ". "
        + _movers_sentence(sens, ("cap_success",), "Capacitive success"),
        "",
        "**Taken, not fitted**: constants from the paper itself (the sensor model α, β, the "
        "electrode's size, the share of women), from the literature (ANSUR II "
        "anthropometry, material properties) or measured from the shipped calibration "
        "sweeps (`tests/data/hrl-calibration`: noise, contact saturation).",
        "",
        "**Assumed** (no source; off by default, each sweepable by name): sudden "
        "movements while the arm is held still (`behaviour.sudden_static_rate_per_min`: "
        "the paper reports contacts only in the demos), fist-height drift over a session, "
        "learning across trials, an operator who records a wrong outcome, drop-out "
        "(`behaviour.*`). With them off the paper's design table is what it was."
        + ("" if _sudden_on() else " " + SUDDEN_OFF),
        "",
        "**Not modelled**, so a study that depends on them cannot be designed with this simulator:",
        "",
        "- coupling that varies along the arm and hysteresis between upward and downward "
        "sweeps: the real sweeps show both (section *Against the real sweeps*); the "
        "simulated sensor has one α, β per person and no memory;",
        "- start-of-trial interference (the paper's operators handled the garment and the "
        "participant settled at the start of a trial: the sim starts clean);",
        "- the PR2's true response to its commands and the participants' true hand speed: "
        "neither is fitted, and the simulated tracking error is below the paper's (section "
        "*Tracking error*);",
        "- the ~1 mm, ~10 Hz ripple of the paper's bump figure (the sim's bump is smooth);",
        "- the up-to-25 cm transit lag of the sag model far out along the arm, an artefact "
        "for which `rigs/sim.yaml` raises its following-error limit to 35 cm (a real rig "
        "keeps 10 cm);",
        "- sudden movements are modelled only as brief vertical hand pulses; twisting, "
        "pulling the arm back and talking are not.",
        "",
        "## Side by side",
        "",
        "| finding | paper | simulation | agrees |",
        "| --- | --- | --- | --- |",
    ]
    labels = {
        "ol_near": "open loop, 5 and 10 cm: success share",
        "ol_far_failed": "open loop, 15 and 20 cm: failure share (caught or missed)",
        "ol_15_caught": "open loop, 15 cm: caught share (model's split)",
        "ol_20_missed": "open loop, 20 cm: missed share (model's split)",
        "cap_success": "capacitive, every height: success share",
        "band": "capacitive: median share of a trial within 4-6 cm (after settling)",
        "bump_cm": "open loop: start bump (cm, mean ± SD)",
        "track_cm": "tilt + long-sleeve demos: mean tracking error (cm)",
        "gown_contacts": "gown tilt demo: contacts (estimate < 0.5 cm)",
        "cardigan_contacts": "cardigan demo: contacts",
        "calib_r2": "calibration: R² of the paper's model, all participants",
        "calib_sd_cm": "calibration: distance SD across participants (cm)",
    }
    for k, label in labels.items():
        v = f[k]
        value = _fmt(v)
        if k == "bump_cm":
            value = f"{_fmt(v)} ± {_fmt(_sd(bumps))}"
        if k.endswith("contacts"):
            value = f"{_fmt(v, 0)} in {trials_per_demo[k]} trials"
        ok = matches(k, v, trials_per_demo.get(k, 1))
        out.append(f"| {label} | {PAPER[k]} | {value} | {_agree(ok)} |")
    out += [
        "",
        f"With every sample of the sweeps (to contact and 15 cm up, as the paper's "
        f"figure shows them) the paper's model scores R² {_fmt(lab_r2, 3)} and the "
        f"distance SD across participants is {_fmt(lab_sd)} cm; the table uses the "
        "samples within the 10 cm sensing range and out of contact "
        "(`analysis.calibration.DEFAULT_SELECTION`).",
        "",
        "### Success by start height and method",
        "",
        *_cells_md(rows),
        "",
        f"![success]({figures[0]})",
        "",
        "### Estimated distance during capacitive control",
        "",
        f"![distance]({figures[1]})",
        "",
        "### The start bump of the open-loop pulls",
        "",
        f"![bump]({figures[2]})",
        "",
        "### Arm-motion demos: tracking and contacts",
        "",
        *_demo_md(rows),
        "",
        "Paper: the gown demo made contact with 2 of the 10 participants (3 contacts of "
        "~0.1-0.4 s, under 5 N; one under 0.5 N); the cardigan demo made 2 contacts "
        "shorter than 0.4 s, under 2 N; tracking error ~1.5 cm with and without the "
        "long-sleeve shirt.",
        "",
        *_real_md(rows, figures[3]),
        *_tracking_md(f, extra, sens),
        "## Where the simulation does not match, and why",
        "",
        *_mismatches(f, trials_per_demo, rows),
        "",
    ]
    if sens:
        out += _sensitivity_md(sens, args, trials_per_demo_reduced(sens))
    out += _constants_md()
    return "\n".join(out) + "\n"


# Measured by `python bench/fit_sudden.py` (the demos only, 10 participants, seeds
# 0-3; the figures are per run of 10 demos of each kind): why the sudden movements of
# the demos stay off. Rewrite it when they are refitted.
SUDDEN_OFF = (
    "The sudden movements of the demos (`behaviour.sudden_rate_per_min`, with their "
    "amplitude, speed and hold) are off too, although the paper's contacts came from "
    "human motion (3 contacts of 0.1-0.4 s under 5 N with 2 of 10 people in the gown "
    "demo, 2 under 2 N in the cardigan's): no setting measured gives the paper's count "
    "with contacts that light. Measured with `python bench/fit_sudden.py --seeds 0,1,2,3 "
    "--set NAME=VALUE…` (the demos only, 10 participants, 4 seeds; mean contacts per run "
    "of 10 demos): at 3/min, 4-7 cm, 8-15 cm/s the gown tilt demo makes 0.8, the "
    "long-sleeve demo 1.2 and the cardigan demo 0.5, and 4 of the 8 gown contacts reach "
    "6.2-10.9 N (force stops at 10 N); gentler movements (4-6 cm at 6-10 cm/s, 0.1-0.4 s) "
    "at 12/min, a sudden movement every 5 s, keep the gown tilt demo's under 5 N (peak "
    "2.6 N) but make only 0.8 per run there (paper: 3), and a long-sleeve contact still "
    "reaches 8.7 N and a cardigan one 3.5 N; slower than ~9 cm/s (4-7 or 5-8 cm at "
    "4-9 cm/s, 12/min, seeds 0-1) the loop follows and there is at most one contact in "
    "60 demos. "
    "The simulated contact turns on steeply with the movement's speed: below ~9-10 cm/s "
    "the loop follows, above it the plate presses in by the speed's excess times the "
    "loop's lag at 1.5 N/mm (`contact.skin_stiffness_n_m`), and a movement during the "
    "engine's 0.3 s hold at the end of the pull, when nothing follows the arm, presses "
    "hardest. The paper's count at its force would need the movements' speed tuned to "
    "within about 1 cm/s of that threshold, which is no description of people, or an arm "
    "that yields when pressed (at the elbow and shoulder, not only the skin), which the "
    "contact model does not have. So the contact findings below are not reproduced."
)


def _sudden_on() -> bool:
    return DEFAULT.behaviour.sudden_rate_per_min > 0.0


def _sudden_fitted(sens: SensRows | None) -> list[str]:
    """The model card's line on the sudden movements when they are on (fitted)."""
    if not _sudden_on():
        return []
    b = DEFAULT.behaviour

    def pair(v: tuple[float, float], scale: float, unit: str) -> str:
        return f"{v[0] * scale:g}-{v[1] * scale:g} {unit}"

    return [
        "- The demos' contacts (their count, length and force) follow from the sudden "
        "arm movements in the random-tilt demos, `behaviour.sudden_rate_per_min` "
        f"({b.sudden_rate_per_min:g}/min), `behaviour.sudden_amplitude_range_m` "
        f"({pair(b.sudden_amplitude_range_m, 100, 'cm')}), "
        f"`behaviour.sudden_speed_range_m_s` ({pair(b.sudden_speed_range_m_s, 100, 'cm/s')}) "
        f"and `behaviour.sudden_hold_range_s` ({pair(b.sudden_hold_range_s, 1, 's')}), "
        "fitted to the paper's few contacts in the demos (3 of 0.1-0.4 s under 5 N in the "
        "gown demo, 2 in the cardigan's) with `python bench/fit_sudden.py` (the demos "
        "only, 10 participants, several seeds: the figures are in each constant's source "
        "below). The contact findings are therefore **not predictions**: the sim "
        "reproduces them because they were fitted. The force of a contact is the F/T "
        "sensor's reading of the simulated skin contact (`contact.skin_stiffness_n_m` "
        "times the depth the plate presses in, with the participant's withdrawal), never "
        "clipped. " + _movers_sentence(sens, ("gown_contacts", "cardigan_contacts"), "It")
    ]


def _real_md(rows: Sequence[Row], figure: str) -> list[str]:
    """The section comparing the simulated sensor with the lab's real sweeps."""
    pooled, real, _, hyst = real_calibration()
    sim_fit, sim_rmse = sim_calibration_misfit(rows)
    alphas = [r.alpha_m for r in real]
    betas = [r.beta_counts for r in real]
    rmses = [r.rmse_pooled_cm for r in real]
    lines = [
        "### Against the real sweeps",
        "",
        "The twelve real sweeps in `tests/data/hrl-calibration` (the lab's later tool, six "
        "places along one arm, up and down) against the tool's own fit: "
        "`trialrunner calibrate fit tests/data/hrl-calibration/*.csv` (the same code, "
        "`analysis.calibration.fit_sweeps`, 0-10 cm out of contact) gives α = "
        f"{pooled.alpha_m:.3f} m·count, β = {pooled.beta_counts:.3f}, R² {pooled.r2:.3f}, "
        f"RMSE {pooled.rmse_m / CM:.2f} cm. Fitted one sweep at a time, α runs "
        f"{min(alphas):.2f}-{max(alphas):.2f} m·count and β {min(betas):.1f}-{max(betas):.1f}: "
        "the coupling varies along the arm (and between up and down). Up and down sweeps "
        "at the same place do not read the same at the same height (hysteresis; the median "
        "of 1 − ΔC_down/ΔC_up at 2-8 cm, positive where the downward sweep reads lower, by "
        "place: "
        + ", ".join(f"{k} m {100 * v:.0f} %" for k, v in hyst.items())
        + "). Under the one pooled fit the real sweeps miss by "
        f"{min(rmses):.2f}-{max(rmses):.2f} cm RMS each (table); the simulated sweeps "
        "(the same fit on them"
        + (
            f": α = {sim_fit.alpha_m:.3f} m·count, β = {sim_fit.beta_counts:.3f}) miss by "
            f"{sim_rmse:.2f} cm RMS"
            if sim_fit is not None and sim_rmse is not None
            else ") are not in this run"
        )
        + ". **The simulator models neither along-arm coupling nor hysteresis**: its sensor "
        "has one α, β per person and no memory, so its only misfit is noise and "
        "quantization. The figure shows the real sweeps with the tool's fit (left) and "
        "the residuals of that fit by 1 cm bin, real against simulated (right): the structured "
        "residuals of the real sweeps are what the simulation is missing. A study whose "
        "answer depends on where along the arm the plate is, or on the direction it "
        "approaches from, cannot be designed with it until they are modelled.",
        "",
        f"![calibration]({figure})",
        "",
        "| sweep | α (m·count) | β (count) | RMS under the pooled fit (cm) "
        "| mean bias of the pooled fit (cm) |",
        "| --- | --- | --- | --- | --- |",
    ]
    for r in real:
        lines.append(f"| {r.name} | {r.alpha_m:.3f} | {r.beta_counts:.2f} | "
                     f"{r.rmse_pooled_cm:.2f} | {r.bias_pooled_cm:+.2f} |")  # fmt: skip
    return [*lines, ""]


def _tracking_md(
    f: dict[str, float | None], extra: dict[str, Any], sens: SensRows | None = None
) -> list[str]:
    track = f.get("track_cm")
    slow = extra.get("track_kp015_cm")
    if track is None:
        return []
    found = {(k[0], k[1]): v.get("track_cm") for k, v in (sens or []) if len(k) == 2}

    def pair(name: str) -> str | None:
        lo, hi = found.get((name, 0.75)), found.get((name, 1.25))
        return None if lo is None or hi is None else f"{lo:.2f} and {hi:.2f} cm"

    speed, lags = pair("population.tilt_speed_fraction_range"), pair("manipulator.tau_s")
    what = (
        f" What sets it here is the hand speed (× 0.75 and × 1.25: {speed}) far more than "
        f"the arm's two lags (`manipulator.tau_s` × 0.75 and × 1.25: {lags})."
        if speed and lags
        else ""
    )
    return [
        "### Tracking error",
        "",
        f"The tilt and long-sleeve demos track with {track:.2f} cm mean |d − d_desired| at "
        f"the paper's Kp = 0.3, against the paper's ~1.5 cm: {100 * (1 - track / 1.5):.0f} % "
        "low."
        + what
        + " The paper shows its tracking figure only at Kp = 0.15"
        + (
            f"; at Kp = 0.15 the simulated demos track with {slow:.2f} cm (the same demos, "
            "participants and seeds)"
            if slow is not None
            else ""
        )
        + ". Neither the arm's response (two 0.12 s lags, chosen) nor the participants' "
        "hand speed is fitted to the paper's figure (its data are not in the repository): "
        "this is a gap, not an agreement. A study whose answer depends on tracking error "
        "(a set point, a speed limit, a contact rate) should treat the simulated tracking "
        "as optimistic by about this much, or sweep the hand speed and "
        "`manipulator.tau_s`.",
        "",
    ]


def _base_of(key: Any, sens: SensRows) -> dict[str, Any]:
    """The row a setting is compared with: the calibration sweeps' own base for the
    settings that run only them, else the main study."""
    if SENSITIVITY.get(key[0]) == ("calibration",):
        for k, f in sens:
            if k[0] == CALIB_BASE:
                return f
    return sens[0][1]


def _is_setting(key: Any) -> bool:
    return len(key) == 2 and key[0] != CALIB_BASE


def _movers(sens: list[tuple[Any, dict[str, float | None]]], names: Sequence[str]) -> list[str]:
    """Constants whose ±25 % changes whether any of ``names`` agrees with the paper."""
    demo = trials_per_demo_reduced(sens)
    out = []
    for key, f in sens[1:]:
        base = _base_of(key, sens)
        if _is_setting(key) and any(
            matches(k, base[k], demo) != matches(k, f[k], demo)
            for k in names
            if f.get(k) is not None
        ):
            shown = f"{key[1]:g} cm" if key[0].startswith("rig.") else f"× {key[1]}"
            out.append(f"`{key[0]}` {shown}")
    return out


def _movers_sentence(
    sens: list[tuple[Any, dict[str, float | None]]] | None, names: Sequence[str], what: str
) -> str:
    if not sens:
        return "(Run the sensitivity part to see which constants move it.)"
    movers = _movers(sens, names)
    total = int(getattr(_ARGS, "sens_total", 0) or 0)
    scope = (
        f"each of the {len(sens) - 1} constant settings measured so far (of {total - 1})"
        if total and len(sens) < total
        else "each setting of the sensitivity study (below)"
    )
    if not movers:
        return f"{what} agrees with the paper with {scope}."
    return (
        f"Of {scope}, these make it stop agreeing with the paper (sensitivity table): "
        f"{', '.join(movers)}."
    )


def trials_per_demo_reduced(sens: list[tuple[Any, dict[str, float | None]]]) -> int:
    return int(sens[0][1].get("_demo_trials") or 1)


def _shown_args() -> list[str]:
    """The command's arguments without where results were kept or read from."""
    shown, skip = [], False
    for a in sys.argv[1:]:
        if skip or a in ("--save-results", "--from-results", "--reuse-study"):
            skip = not skip
            continue
        shown.append(a)
    return shown


def _agree(ok: bool | None) -> str:
    return "n/a" if ok is None else ("yes" if ok else "**no**")


def _mismatches(
    f: dict[str, float | None], per_demo: dict[str, int], rows: Sequence[Row] = ()
) -> list[str]:
    lines = []
    why = {
        "bump_cm": "the sag model is a fitted, first-order stand-in for the PR2's low-gain "
        "joint controllers; its size depends on the trial-to-trial draw and on the reach.",
        "track_cm": "the simulated participants' tilt speed and the estimate's noise set the "
        "error; the paper's participants moved as they liked, and the sim's motion profile "
        "(random targets at 85-100 % of 5 cm/s) is a guess at that (section *Tracking "
        "error*).",
        "gown_contacts": "contacts need the arm to move toward the plate faster than the "
        "loop follows: the sudden movements (fitted to the paper's few contacts: see the "
        "model card). A few per 10 demos is a rare event: the count of one run of 10 "
        "participants varies from seed to seed (`python bench/fit_sudden.py`), and 0 is "
        "a likely draw."
        if _sudden_on()
        else "contacts need the arm to move toward the plate faster than the loop follows; "
        "the simulated participants make no sudden movements by default "
        "(`behaviour.sudden_rate_per_min` = 0), because no setting measured gives the "
        "paper's count with contacts under 5 N (the model card, *Assumed*, has the "
        "figures).",
        "cardigan_contacts": "as for the gown.",
        "calib_r2": "the simulated sensor follows the paper's model by construction "
        "(α, β are the paper's), so its only misfit is noise and quantization.",
        "calib_sd_cm": "the between-person spread of the coupling is fitted (see above).",
        "band": "the estimate leaves the band near the shoulder where the arm thickens.",
    }
    for k, v in f.items():
        ok = matches(k, v, per_demo.get(k, 1))
        if ok is False:
            lines.append(f"- **{k}** = {_fmt(v)} (paper: {PAPER[k]}): {why.get(k, '')}")

    peaks = {c: max((x[1] for r in rows if r.kind == "demo" and r.condition == c
                     for x in r.contacts), default=None) for c in DEMOS}  # fmt: skip
    over = {
        c: p for c, p in peaks.items() if p is not None and p > (2.0 if c == "cardigan" else 5.0)
    }
    if over:
        lines.append(
            "- **Contact force**: "
            + ", ".join(f"{c} {p:.1f} N" for c, p in over.items())
            + " (paper: gown contacts under 5 N, cardigan under 2 N)."
        )
    track = f.get("track_cm")
    if track is not None and track < 1.3 and matches("track_cm", track, 1):
        lines.append(
            f"- **Tracking error** {track:.2f} cm is below the paper's ~1.5 cm (it agrees "
            "within the band used here, 1-2 cm): " + why["track_cm"]
        )
    return lines or ["Every finding above agrees with the paper within the stated bands."]


def _sensitivity_md(
    sens: list[tuple[Any, dict[str, Any]]], args: argparse.Namespace, demo_trials: int
) -> list[str]:
    keys = list(PAPER)
    head = ["setting", "value", "runs", *keys]
    total = int(getattr(args, "sens_total", 0) or 0)
    partial = (
        f" **Partial: {len(sens)} of {total} rows were measured before the run was "
        "stopped** (the rows below are complete; the rest were not run)."
        if total and len(sens) < total
        else ""
    )
    lines = [
        "## Sensitivity: every fitted constant, the chosen ones on a finding's path, the rig's "
        "lead-in",
        "",
        f"{args.sensitivity_participants} participants (SIM01…), seed {args.seed}, every "
        "repetition (5 per start height and method; each demo once), the same seeds for "
        "every row (common random numbers: a change is the setting's effect, not a new "
        "draw). The base row is the main study above. Each other row sets one constant to "
        "0.75 or 1.25 of its value (a pair, men and women or low and high, as a whole) or "
        "the rig's `workcell.lead_in_cm` (5 cm in `rigs/sim.yaml`) to another value, and "
        "runs every repetition of the trials the setting acts on (column *runs*): the "
        "demos for the arm-motion, sudden-movement and withdrawal constants, the open-loop "
        "trials for the garment's geometry, the fist's size, the placement error and the "
        "sag, the calibration sweeps (all six places) for the coupling's spread, the "
        "capacitive trials for the lead-in; a finding those trials do not measure is n/a. "
        "The coupling's spread (`population.alpha_sd`, `beta_sd`) also moves each "
        "person's estimate in the capacitive trials; its rows measure only the "
        "calibration findings it was fitted to, against their own base (the row "
        f"*{CALIB_BASE}*, the shipped constants): the sweeps alone read differently from "
        "the sweeps at the end of a whole session (compare the two base rows). Each cell "
        "is the finding with its 95 % "
        f"interval over participants (percentile bootstrap, {BOOTSTRAP} resamples of the "
        "participants with their trials; the calibration findings without one); **bold** "
        "where the value no longer agrees with the paper (the side-by-side bands). The "
        "interval says how well a study of this size pins the finding down; a "
        "`population.*` constant also changes who is drawn. Every fitted constant is "
        "varied. " + _not_varied_sentence() + partial,
        "",
        "| " + " | ".join(head) + " |",
        "| " + " | ".join("---" for _ in head) + " |",
    ]
    for key, f in sens:
        name, factor = key[0], key[1]
        if len(key) > 2:
            lines.append(f"| `{name}` | × {factor} | | " + " | ".join(key[2] for _ in keys) + " |")
            continue
        cells = []
        ci = f.get("_ci") or {}
        for k in keys:
            ok = matches(k, f[k], demo_trials)
            digits = 0 if k.endswith("contacts") else 2
            text = _fmt(f[k], digits)
            if ci.get(k) is not None and not k.endswith("contacts"):
                lo, hi = ci[k]
                text += f" [{lo:.{digits}f}–{hi:.{digits}f}]"
            cells.append(f"**{text}**" if ok is False else text)
        shown = f"{factor:g} cm" if name.startswith("rig.") else f"× {factor}"
        shown = "shipped" if name == CALIB_BASE else shown
        runs = "the study (main run)" if name == "base" else scope_of(name)
        lines.append(f"| `{name}` | {shown} | {runs} | " + " | ".join(cells) + " |")
    moved = sorted(
        {f"`{key[0]}` {key[1]:g}" for key, f in sens[1:]
         if _is_setting(key) and _flips(_base_of(key, sens), f, demo_trials)}
    )  # fmt: skip
    lines += [
        "",
        "The demos' hand speed is `max_speed_cm_s` × `population.tilt_speed_fraction_range` "
        "× `motion.cruise_fraction_range` (`sim/motion.py`), so the two motion constants "
        "act only through their product: scaling either is the same setting, and their "
        "rows agree to the digit (the same draws, scaled). At × 1.25 the hand moves faster "
        "than the protocol's 5 cm/s (the fraction exceeds 1). "
        + (
            "Contact counts are rare events (a few in 10 demos): their flips say little. "
            if _sudden_on()
            else "There are no contacts to count (the sudden movements are off: the model "
            "card says why), so the contact cells are 0 in every row. "
        )
        + _speed_sentence(sens, demo_trials),
        "",
        "Settings that change whether a finding agrees with the paper: "
        + (", ".join(moved) if moved else "none")
        + ".",
        "",
    ]
    return lines


def _speed_sentence(sens: SensRows, demo_trials: int) -> str:
    """What the hand speed's ±25 % does to the tracking finding, from the rows."""
    found = {(k[0], k[1]): f.get("track_cm") for k, f in sens if len(k) == 2}
    name = "population.tilt_speed_fraction_range"
    lo, hi = found.get((name, 0.75)), found.get((name, 1.25))
    if lo is None or hi is None:
        return ""
    out = [
        f"{label} ({v:.2f} cm)"
        for label, v in (("25 % slower", lo), ("25 % faster", hi))
        if not matches("track_cm", v, demo_trials)
    ]
    return (
        f"The tracking error follows the chosen hand speed: {lo:.2f} cm 25 % slower, "
        f"{hi:.2f} cm 25 % faster"
        + (f"; it leaves the paper's band {' and '.join(out)}." if out else ", both in the band.")
    )


def _not_varied_sentence() -> str:
    """Which chosen constants the table leaves out, and why."""
    varied = set(SENSITIVITY)
    chosen = [c for c in constants() if c.provenance.value in ("chosen", "assumed", "fitted")
              and c.name not in varied and not isinstance(c.default, int)]  # fmt: skip
    off = [c.name for c in chosen if c.default == 0 or c.default == (0, 0)
           or (c.name in SUDDEN and not _sudden_on())]  # fmt: skip
    idle = [c.name for c in chosen if c.name in WITHDRAW and not _sudden_on()]
    why = [f"`{c.name}` ({NOT_VARIED[c.name]})" for c in chosen if c.name in NOT_VARIED]
    rest = [f"`{c.name}`" for c in chosen
            if c.name not in NOT_VARIED and c.name not in off and c.name not in idle]  # fmt: skip
    return (
        "Not varied: the constants taken from the paper, the literature or the real sweeps "
        "(not fitted: the table at the end); the behaviours off by default ("
        + ", ".join(f"`{n}`" for n in off)
        + ": at 0 a rate or share stays 0, and the sudden movements' shape acts on "
        "nothing while their rate is 0); "
        + "".join(
            f"`{n}` (the withdrawal from a contact: without sudden movements the demos make none); "
            for n in idle
        )
        + "; ".join(why)
        + "; and these chosen constants, not varied in this one run on a shared 2-core "
        "machine (some may act on a finding; sweep them with `trialrunner sweep` and a "
        "`sim:` axis, as `sweeps/sim-sensitivity.yaml` does for some): " + ", ".join(rest) + "."
    )


def _flips(base: dict[str, Any], f: dict[str, Any], demo_trials: int) -> bool:
    return any(
        matches(k, base[k], demo_trials) != matches(k, f[k], demo_trials)
        for k in PAPER
        if f.get(k) is not None  # a finding the row did not measure cannot flip
    )


def _constants_md() -> list[str]:
    lines = [
        "## Every simulation constant",
        "",
        "Provenance: **paper** (stated in the paper), **literature** (ANSUR II, "
        "datasheets, material tables), **measured** (from the shipped calibration sweeps), "
        "**fitted** (tuned so the sim reproduces a finding of the paper: that finding is "
        "not a prediction), **chosen** (a plausible value, neither measured nor fitted). "
        "Override any of them by name: `trialrunner dry-run … --sim-constant "
        "garment.hang_fraction=0.7`, or `SimConstants().with_overrides({...})`.",
        "",
        "| constant | value | unit | provenance | source |",
        "| --- | --- | --- | --- | --- |",
    ]
    for c in constants():
        value = (
            ", ".join(f"{v:g}" for v in c.default)
            if isinstance(c.default, tuple)
            else f"{c.default:g}"
        )
        lines.append(
            f"| `{c.name}` | {value} | {c.unit} | {c.provenance.value} | "
            f"{c.source.replace('|', '/')} |"
        )
    return lines


# ---- main -------------------------------------------------------------------------------


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--participants", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--sensitivity-participants", type=int, default=10)
    ap.add_argument("--no-sensitivity", action="store_true")
    ap.add_argument("--out", type=Path, default=REPO / "docs")
    ap.add_argument("--save-results", type=Path, metavar="JSON", help="keep the run's results")
    ap.add_argument("--reuse-study", type=Path, metavar="JSON", help="the study from saved results")
    ap.add_argument(
        "--from-results", type=Path, metavar="JSON", help="write the document from saved results"
    )
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.from_results is not None:  # regenerate the document from a saved run
        saved = pickle_free_load(args.from_results)
        rows, sens, timing = saved["rows"], saved["sens"], saved["timing"]
        for k in ("participants", "seed", "workers", "sensitivity_participants"):
            setattr(args, k, saved["args"][k])
        args.command = saved.get("command")
        args.sens_total = timing.get("sensitivity_rows_of")
    elif args.reuse_study is not None:  # the study from a saved run; the sensitivity anew
        saved = pickle_free_load(args.reuse_study)
        rows, timing = saved["rows"], saved["timing"]
        sens = _sensitivity_timed(args, rows, timing)
    else:
        rows, sens, timing = _run(args)
        if args.save_results is not None:
            save_results(args.save_results, rows, sens, timing, args)
    global _ARGS
    _ARGS = args
    figures = _figures(rows, args.out)
    doc = document(
        rows, sens, timing, args, figures, {"track_kp015_cm": timing.get("track_kp015_cm")}
    )
    (args.out / "validation.md").write_text(doc)
    print(f"wrote {args.out / 'validation.md'} and {len(figures)} figures")


def _run(
    args: argparse.Namespace,
) -> tuple[list[Row], SensRows | None, dict[str, float]]:
    """The study, then the sensitivity runs; with ``--save-results`` the results are
    kept after the study and after every sensitivity row (a partial run still counts)."""
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    numbers = range(1, args.participants + 1)
    rows = run_study([Job(n, args.seed) for n in numbers], args.workers)
    timing["main"] = time.perf_counter() - t0
    print(f"study: {len(rows)} attempts in {timing['main']:.1f} s", flush=True)
    for k, v in findings(rows).items():
        print(f"  {k:>18}: {_fmt(v, 3)}   (paper: {PAPER[k]})")
    slow = run_study([Job(n, args.seed, demos_kp=0.15) for n in numbers], args.workers)
    track = _mean(r.tracking_cm for r in slow if r.condition in ("tilt", "long-sleeve"))
    if track is not None:
        timing["track_kp015_cm"] = track
    print(f"  demos at Kp 0.15: tracking {_fmt(track, 3)} cm", flush=True)
    if args.save_results is not None:
        save_results(args.save_results, rows, None, timing, args)
    sens = None if args.no_sensitivity else _sensitivity_timed(args, rows, timing)
    return rows, sens, timing


def _sensitivity_timed(
    args: argparse.Namespace, rows: list[Row], timing: dict[str, float]
) -> SensRows:
    t1 = time.perf_counter()

    def progress(partial: SensRows, total: int) -> None:
        timing["sensitivity"] = time.perf_counter() - t1
        timing["sensitivity_rows_of"] = float(total)
        if args.save_results is not None:
            save_results(args.save_results, rows, partial, timing, args)

    sens = sensitivity(args, progress, rows)
    timing["sensitivity"] = time.perf_counter() - t1
    print(f"sensitivity: {len(sens)} rows in {timing['sensitivity']:.1f} s", flush=True)
    return sens


def save_results(
    path: Path,
    rows: list[Row],
    sens: list[tuple[Any, dict[str, float | None]]] | None,
    timing: dict[str, float],
    args: argparse.Namespace,
) -> None:
    """The run as JSON (no pickle), so the document can be regenerated without rerunning."""
    keep = ("participants", "seed", "workers", "sensitivity_participants")
    doc = {
        "rows": [asdict(r) for r in rows],
        "sens": None if sens is None else [[list(k), f] for k, f in sens],
        "timing": timing,
        "args": {k: getattr(args, k) for k in keep},
        "command": " ".join(["python bench/validate_sim.py", *_shown_args()]),
    }
    path.write_text(json.dumps(doc))


def pickle_free_load(path: Path) -> dict[str, Any]:
    doc = json.loads(path.read_text())
    rows = []
    for r in doc["rows"]:
        r["contacts"] = [tuple(c) for c in r["contacts"]]
        r["dip_trace"] = [tuple(p) for p in r["dip_trace"]]
        r["sweep"] = None if r["sweep"] is None else tuple(r["sweep"])
        rows.append(Row(**r))
    sens = None if doc["sens"] is None else [(tuple(k), f) for k, f in doc["sens"]]
    return {
        "rows": rows,
        "sens": sens,
        "timing": doc["timing"],
        "args": doc["args"],
        "command": doc.get("command"),
    }


def sensitivity(
    args: argparse.Namespace,
    progress: Callable[[SensRows, int], None] | None = None,
    base_rows: Sequence[Row] | None = None,
) -> SensRows:
    """Every key's findings on the reduced study; ``progress(rows so far, total)`` is
    called as each key completes (the run can be long on a shared machine)."""
    numbers = list(range(1, args.sensitivity_participants + 1))
    # the main study is the base row when it has the same participants and seed
    base = base_rows if base_rows and args.participants == len(numbers) else None
    keys, jobs = sensitivity_jobs(numbers, args.seed, base_given=base is not None)
    out: SensRows = []
    results = _iter_all(jobs, args.workers)
    for key in keys:
        if len(key) > 2:
            out.append((key, {}))
            continue
        if key[0] == "base" and base is not None:
            rows = list(base)
        else:
            rows = [r for _ in numbers for r in next(results)]
        f = findings(rows)
        f["_demo_trials"] = float(
            sum(1 for r in rows if r.kind == "demo" and r.condition == "tilt")
        )
        f["_ci"] = bootstrap(rows, BOOTSTRAP, args.seed)
        out.append((key, f))
        if progress is not None:
            progress(out, len(keys))
    return out


def _iter_all(jobs: Sequence[Job], workers: int) -> Iterator[list[Row]]:
    if workers <= 1:
        yield from (run_job(j) for j in jobs)
        return
    with ProcessPoolExecutor(max_workers=workers) as pool:
        yield from pool.map(run_job, jobs, chunksize=2)


if __name__ == "__main__":
    main()
