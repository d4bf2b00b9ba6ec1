"""Power by simulation: the share of simulated studies that detect an effect, by size.

A sweep with ``replicates: R`` runs R independent simulated studies at every point
(each replicate draws its own participants). With a ``power:`` block, every
replicate × study size n (its first n participants, SIM01 … SIMn, as a lab recruits
them) is analysed on its own, the way the real study would be analysed:

- rows: the final attempts of recorded trials matching ``where``, whose ``between``
  column is one of the two ``levels`` and whose ``outcome`` is known (``success``
  counts as 1 or 0); a participant who dropped out contributes what they did;
- the effect: mean outcome at ``levels[1]`` minus at ``levels[0]`` (a risk
  difference for success), over attempts;
- its interval, clustered by participant (attempts of one person are not
  independent): ``gee`` — a GEE with identity link and independence working
  correlation (the point estimate is the difference above) whose sandwich
  covariance uses the Mancl–DeRouen bias-reduced correction, with a t interval on
  n − 1 degrees of freedom (few clusters make the plain sandwich too narrow);
  ``bootstrap`` — the percentile interval of the effect over ``resamples``
  resamples of participants with replacement;
- detected: the (1 − alpha) interval excludes 0. A study whose participants all
  differ by exactly the same amount (zero spread) detects any non-zero difference;
  one where a level has no rows detects nothing.

Power at (point, n) is detected / R with a Wilson 95 % interval (replicates are
independent, so here the Wilson interval is right). ``studies.csv`` keeps every
simulated study's estimate and interval, ``power.csv`` the curve.
"""

from __future__ import annotations

import csv
import math
import random
import re
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from trialrunner.errors import InputError
from trialrunner.sweep.model import Power
from trialrunner.sweep.stats import wilson
from trialrunner.sweep.table import Row

NUMBER = re.compile(r"^SIM([0-9]+)$")
TOL = 1e-9  # an interval within this of 0 includes it (float rounding of a zero effect)


@dataclass(frozen=True, slots=True)
class Study:
    """One simulated study: a replicate's first n participants at one point."""

    point: int
    replicate: int
    participants: int  # n, the planned size
    analysed: int  # participants with rows at both levels
    attempts: int
    estimate: float | None
    low: float | None
    high: float | None
    detected: bool


@dataclass(frozen=True, slots=True)
class PowerRow:
    point: int
    participants: int
    studies: int
    detected: int
    power: float
    power_low: float
    power_high: float
    mean_estimate: float | None


def require_statsmodels() -> None:
    try:
        import statsmodels  # noqa: F401
    except ImportError:
        raise InputError(
            "power with test: gee needs statsmodels: pip install -e '.[stats]'"
        ) from None


def _same(value: Any, level: Any) -> bool:
    if isinstance(value, bool) or isinstance(level, bool):
        return bool(value == level)
    if isinstance(value, int | float) and isinstance(level, int | float):
        return math.isclose(float(value), float(level))
    return str(value) == str(level)


def _number(participant: str) -> int:
    m = NUMBER.match(participant)
    return int(m.group(1)) if m else 0


def eligible(table: Sequence[Row], spec: Power) -> list[tuple[Row, float, int]]:
    """(row, outcome value, 0 for levels[0] / 1 for levels[1]) of the rows analysed."""
    out = []
    for r in table:
        if not r.get("final") or r.get("recorded") is False:
            continue
        if any(not _same(r.get(k), v) for k, v in spec.where.items()):
            continue
        arm = next((i for i, lv in enumerate(spec.levels) if _same(r.get(spec.between), lv)), None)
        value = r.get(spec.outcome)
        if arm is None or value is None:
            continue
        if isinstance(value, float) and not math.isfinite(value):
            continue
        out.append((r, float(value), arm))
    return out


def _gee(y: np.ndarray, arm: np.ndarray, groups: np.ndarray, alpha: float) -> tuple[float, float]:
    """(estimate, half-width) of the GEE's arm coefficient (participant-clustered)."""
    import statsmodels.api as sm
    from scipy import stats

    x = np.column_stack([np.ones_like(y), arm])
    model = sm.GEE(y, x, groups=groups, family=sm.families.Gaussian(),
                   cov_struct=sm.cov_struct.Independence())  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = model.fit(cov_type="bias_reduced")
    est = float(res.params[1])
    se = float(res.bse[1])
    clusters = len(np.unique(groups))
    t = float(stats.t.ppf(1.0 - alpha / 2.0, max(clusters - 1, 1)))
    return est, t * se if math.isfinite(se) else math.nan


def _bootstrap(
    y: np.ndarray, arm: np.ndarray, groups: np.ndarray, spec: Power, seed: int
) -> tuple[float, float, float]:
    """(estimate, low, high): percentile interval over resampled participants."""
    ids = np.unique(groups)
    s = np.zeros((len(ids), 2))
    c = np.zeros((len(ids), 2))
    where = {g: i for i, g in enumerate(ids)}
    for v, a, g in zip(y, arm, groups, strict=True):
        s[where[g], int(a)] += v
        c[where[g], int(a)] += 1
    est = s[:, 1].sum() / c[:, 1].sum() - s[:, 0].sum() / c[:, 0].sum()
    rng = np.random.default_rng(seed)
    pick = rng.integers(0, len(ids), size=(spec.resamples, len(ids)))
    ss, cc = s[pick].sum(axis=1), c[pick].sum(axis=1)
    ok = (cc[:, 0] > 0) & (cc[:, 1] > 0)
    effects = ss[ok, 1] / cc[ok, 1] - ss[ok, 0] / cc[ok, 0]
    if effects.size == 0:
        return float(est), math.nan, math.nan
    lo, hi = np.quantile(effects, [spec.alpha / 2.0, 1.0 - spec.alpha / 2.0])
    return float(est), float(lo), float(hi)


def analyse(rows: list[tuple[Row, float, int]], spec: Power, seed: int) -> tuple[
    float | None, float | None, float | None, int
]:  # fmt: skip
    """(estimate, low, high, participants analysed) of one simulated study."""
    people = sorted({r["participant"] for r, _, _ in rows})
    both = [p for p in people if {a for r, _, a in rows if r["participant"] == p} == {0, 1}]
    arms = {a for _, _, a in rows}
    if arms != {0, 1}:
        return None, None, None, len(both)
    y = np.array([v for _, v, _ in rows])
    arm = np.array([float(a) for _, _, a in rows])
    groups = np.array([people.index(r["participant"]) for r, _, _ in rows])
    if spec.test == "gee":
        est, half = _gee(y, arm, groups, spec.alpha)
        if not math.isfinite(half):
            return est, None, None, len(both)
        return est, est - half, est + half, len(both)
    est, lo, hi = _bootstrap(y, arm, groups, spec, seed)
    return est, (None if math.isnan(lo) else lo), (None if math.isnan(hi) else hi), len(both)


def studies(table: Sequence[Row], spec: Power, seed: int) -> list[Study]:
    """Every simulated study of the sweep: point × replicate × study size."""
    rows = eligible(table, spec)
    by: dict[tuple[int, int], list[tuple[Row, float, int]]] = {}
    for item in rows:
        r = item[0]
        by.setdefault((int(r["point"]), int(r.get("replicate") or 1)), []).append(item)
    points = sorted({int(r["point"]) for r in table})
    replicates = sorted({int(r.get("replicate") or 1) for r in table})
    out = []
    for point in points:
        for rep in replicates:
            mine = by.get((point, rep), [])
            for n in spec.participants:
                sub = [x for x in mine if _number(x[0]["participant"]) <= n]
                key = f"trialrunner.power:{seed}:{point}:{rep}:{n}"
                boot_seed = random.Random(key).getrandbits(63)
                est, lo, hi, analysed = analyse(sub, spec, boot_seed)
                detected = lo is not None and hi is not None and (lo > TOL or hi < -TOL)
                out.append(Study(point, rep, n, analysed, len(sub), est, lo, hi, detected))
    return out


def curve(results: Sequence[Study]) -> list[PowerRow]:
    out = []
    keys = sorted({(s.point, s.participants) for s in results})
    for point, n in keys:
        mine = [s for s in results if s.point == point and s.participants == n]
        k = sum(s.detected for s in mine)
        lo, hi = wilson(k, len(mine))
        ests = [s.estimate for s in mine if s.estimate is not None]
        out.append(PowerRow(point, n, len(mine), k, k / len(mine), lo, hi,
                            sum(ests) / len(ests) if ests else None))  # fmt: skip
    return out


def write_csv(items: Sequence[Any], path: Path) -> None:
    rows = [asdict(i) for i in items]
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as f:
        if rows:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            for r in rows:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    tmp.replace(path)


def figure(power: Sequence[PowerRow], labels: dict[int, str], spec: Power, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for point in sorted({p.point for p in power}):
        mine = [p for p in power if p.point == point]
        xs = [p.participants for p in mine]
        ax.plot(xs, [p.power for p in mine], marker="o", label=labels.get(point, f"point {point}"))
        ax.fill_between(xs, [p.power_low for p in mine], [p.power_high for p in mine], alpha=0.15)
    ax.axhline(0.8, color="grey", ls="--", lw=1, label="80 %")
    ax.set_ylim(-0.03, 1.03)
    ax.set_xlabel("participants per study")
    ax.set_ylabel("share of simulated studies detecting")
    ax.set_title(f"{spec.outcome}: {spec.levels[1]} vs {spec.levels[0]} ({spec.between}), "
                 f"{spec.test}", fontsize=9)  # fmt: skip
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path


def markdown(power: Sequence[PowerRow], labels: dict[int, str], spec: Power) -> list[str]:
    where = ", ".join(f"{k} = {v}" for k, v in spec.where.items()) or "every row"
    test = (
        "GEE (identity link, independence working correlation), bias-reduced "
        "participant-clustered SE, t interval on n − 1 df"
        if spec.test == "gee"
        else f"participant-level percentile bootstrap ({spec.resamples} resamples)"
    )
    lines = [
        "## Power", "",
        f"Effect: mean `{spec.outcome}` at `{spec.between}` = {spec.levels[1]} minus at "
        f"{spec.levels[0]}, over final attempts of recorded trials with {where}. Each "
        f"simulated study (replicate × its first n participants) is analysed alone: {test}; "
        f"detected when the {100 * (1 - spec.alpha):g} % interval excludes 0. Power: the "
        "share of studies that detect, Wilson 95 % interval over replicates. Every "
        "study: `studies.csv`; the curve: `power.csv`.", "",
        "![power](figures/power.png)", "",
        "| point | participants | studies | detected | power [95 %] | mean effect |",
        "| --- | --- | --- | --- | --- | --- |",
    ]  # fmt: skip
    for p in power:
        eff = "–" if p.mean_estimate is None else f"{p.mean_estimate:.3f}"
        lines.append(
            f"| {labels.get(p.point, p.point)} | {p.participants} | {p.studies} | {p.detected} "
            f"| {100 * p.power:.0f} % [{100 * p.power_low:.0f}–{100 * p.power_high:.0f}] "
            f"| {eff} |"
        )
    return [*lines, ""]
