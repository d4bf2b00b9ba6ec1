"""Fitting the capacitive sensor model d(ΔC) = α / (ΔC + β) to calibration sweeps.

The fit minimises the squared *distance* residuals Σ (d_i − α/(ΔC_i + β))², as the
paper does (Erickson et al. 2018, §III-B: "least squares optimization"; R² 0.969 on
the study's tool). For a fixed β the optimal α is linear least squares,
α(β) = Σ d·u / Σ u² with u = 1/(ΔC + β), so the problem reduces to one dimension:
β is found by a log-spaced scan of offsets above the pole β = −min ΔC (every sample
must have ΔC + β > 0) followed by golden-section refinement inside the best bracket.
numpy only (scipy is not a dependency).

Which samples are used (``Selection``):
- ``DEFAULT_SELECTION`` — samples at or below the sweep's contact threshold (above it
  the plate touches the arm and the distance is 0 whatever ΔC reads, so those samples
  only pull the curve) and within the sensing range (10 cm by default: beyond it the
  paper found readings "mostly indistinguishable", so they carry noise, not shape).
- ``LAB_SELECTION`` — every sample, as the lab's own fit did (hrl-assistive,
  calibration/captoprox.py pools x0.0–x0.3 and shifts dz by the pooled minimum);
  it reproduces the lab's a = 1.101 m·count, b = 6.187.

The generalization check (paper §IV-D) applies one fitted model to each
participant's sweep: R² per participant and the SD of distance across participants
at equal ΔC (the paper: < 0.2 cm averaged over all capacitance measurements).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from trialrunner.errors import TrialrunnerError

FloatArray = npt.NDArray[np.float64]
CM = 0.01
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
# β offsets above the pole scanned before refinement (counts): 1e-4 … 1e5.
_SCAN_OFFSETS = np.logspace(-4.0, 5.0, 361)


class CalibrationError(TrialrunnerError, ValueError):
    """The samples cannot determine the model (too few, no curvature, wrong sign)."""


@dataclass(frozen=True, slots=True)
class Sweep:
    """ΔC and distance above the arm of one calibration sweep (one file or attempt)."""

    source: str  # where it came from (a file name), for reports
    group: str  # the participant (recorded sweeps) or the file (lab CSVs)
    delta_c: FloatArray  # baseline-corrected counts, positive toward the arm
    distance_m: FloatArray  # plate height above the contact point (m)
    contact_delta_c_counts: float = 300.0  # above this the plate touches the arm


@dataclass(frozen=True, slots=True)
class Selection:
    """Which samples of a sweep enter the fit."""

    max_distance_m: float | None = 0.10  # sensing range; None keeps every height
    exclude_contact: bool = True  # drop samples with ΔC above the contact threshold

    def mask(self, sweep: Sweep) -> npt.NDArray[np.bool_]:
        keep = np.isfinite(sweep.delta_c) & np.isfinite(sweep.distance_m)
        if self.exclude_contact:
            keep &= sweep.delta_c <= sweep.contact_delta_c_counts
        if self.max_distance_m is not None:
            keep &= sweep.distance_m <= self.max_distance_m
        return keep

    def describe(self) -> dict[str, Any]:
        return {
            "max_distance_cm": None if self.max_distance_m is None else self.max_distance_m / CM,
            "exclude_contact": self.exclude_contact,
        }


DEFAULT_SELECTION = Selection()
LAB_SELECTION = Selection(max_distance_m=None, exclude_contact=False)


@dataclass(frozen=True, slots=True)
class Fit:
    """A fitted model with its quality and the data ranges it rests on."""

    alpha_m: float  # m·count
    beta_counts: float
    r2: float
    rmse_m: float
    n: int
    delta_c_range_counts: tuple[float, float]
    distance_range_m: tuple[float, float]
    sources: tuple[str, ...] = ()
    selection: Selection = field(default_factory=Selection)

    @property
    def alpha_cm(self) -> float:
        return self.alpha_m / CM

    def distance_m(self, delta_c: FloatArray) -> FloatArray:
        return np.asarray(self.alpha_m / (delta_c + self.beta_counts), dtype=np.float64)

    def to_json(self) -> dict[str, Any]:
        return {
            "alpha_cm": self.alpha_cm,
            "alpha_m_counts": self.alpha_m,
            "beta_counts": self.beta_counts,
            "r2": self.r2,
            "rmse_cm": self.rmse_m / CM,
            "n": self.n,
            "delta_c_min_counts": self.delta_c_range_counts[0],
            "delta_c_max_counts": self.delta_c_range_counts[1],
            "distance_min_cm": self.distance_range_m[0] / CM,
            "distance_max_cm": self.distance_range_m[1] / CM,
            "selection": self.selection.describe(),
            "sources": list(self.sources),
        }


def _profile_sse(dc: FloatArray, d: FloatArray, beta: float) -> tuple[float, float]:
    """(SSE, α) at the optimal α for this β."""
    u = 1.0 / (dc + beta)
    alpha = float(np.dot(d, u) / np.dot(u, u))
    r = d - alpha * u
    return float(np.dot(r, r)), alpha


def _golden(dc: FloatArray, d: FloatArray, lo: float, hi: float) -> float:
    """Minimise the profile SSE over β in [lo, hi] (unimodal there) by golden section."""
    a, b = lo, hi
    c, e = b - _GOLDEN * (b - a), a + _GOLDEN * (b - a)
    fc, fe = _profile_sse(dc, d, c)[0], _profile_sse(dc, d, e)[0]
    while b - a > 1e-10 * (1.0 + abs(a)):
        if fc < fe:
            b, e, fe = e, c, fc
            c = b - _GOLDEN * (b - a)
            fc = _profile_sse(dc, d, c)[0]
        else:
            a, c, fc = c, e, fe
            e = a + _GOLDEN * (b - a)
            fe = _profile_sse(dc, d, e)[0]
    return (a + b) / 2.0


def fit_arrays(delta_c: FloatArray, distance_m: FloatArray) -> tuple[float, float, float]:
    """Least-squares (α in m·count, β in counts, SSE in m²) of d = α/(ΔC + β)."""
    dc = np.asarray(delta_c, dtype=np.float64)
    d = np.asarray(distance_m, dtype=np.float64)
    if dc.shape != d.shape or dc.ndim != 1:
        raise CalibrationError("ΔC and distance must be 1-D arrays of the same length")
    if dc.size < 3:
        raise CalibrationError(f"need at least 3 samples to fit, got {dc.size}")
    if float(np.ptp(dc)) <= 0.0 or float(np.ptp(d)) <= 0.0:
        raise CalibrationError("ΔC or distance does not vary: the curve is undetermined")
    if float(np.corrcoef(dc, d)[0, 1]) >= 0.0:
        raise CalibrationError("distance grows with ΔC: is ΔC's sign inverted?")
    pole = -float(dc.min())
    betas = pole + _SCAN_OFFSETS
    sse = np.array([_profile_sse(dc, d, float(b))[0] for b in betas])
    i = int(np.argmin(sse))
    if i == len(betas) - 1:
        raise CalibrationError(
            "distance does not fall off as 1/ΔC (best β is unbounded): check the sweep"
        )
    lo = float(betas[i - 1]) if i > 0 else pole + 0.5 * float(_SCAN_OFFSETS[0])
    beta = _golden(dc, d, lo, float(betas[i + 1]))
    err, alpha = _profile_sse(dc, d, beta)
    if alpha <= 0.0:
        raise CalibrationError("distance grows with ΔC (α ≤ 0): is ΔC's sign inverted?")
    return alpha, beta, err


def _quality(d: FloatArray, sse: float) -> tuple[float, float]:
    """(R², RMSE in m) of distance predictions with this residual sum of squares."""
    sst = float(np.sum((d - d.mean()) ** 2))
    return 1.0 - sse / sst if sst > 0 else float("nan"), math.sqrt(sse / d.size)


def selected(sweeps: Sequence[Sweep], selection: Selection) -> tuple[FloatArray, FloatArray]:
    """The pooled (ΔC, distance) samples of ``sweeps`` that ``selection`` keeps."""
    masks = [selection.mask(s) for s in sweeps]
    dc = np.concatenate([s.delta_c[m] for s, m in zip(sweeps, masks, strict=True)])
    d = np.concatenate([s.distance_m[m] for s, m in zip(sweeps, masks, strict=True)])
    return dc, d


def fit_sweeps(sweeps: Sequence[Sweep], selection: Selection = DEFAULT_SELECTION) -> Fit:
    """Fit one model to the pooled selected samples of all ``sweeps``."""
    if not sweeps:
        raise CalibrationError("no sweeps to fit")
    dc, d = selected(sweeps, selection)
    alpha, beta, sse = fit_arrays(dc, d)
    r2, rmse = _quality(d, sse)
    return Fit(
        alpha_m=alpha,
        beta_counts=beta,
        r2=r2,
        rmse_m=rmse,
        n=int(d.size),
        delta_c_range_counts=(float(dc.min()), float(dc.max())),
        distance_range_m=(float(d.min()), float(d.max())),
        sources=tuple(s.source for s in sweeps),
        selection=selection,
    )


@dataclass(frozen=True, slots=True)
class GroupScore:
    group: str
    n: int
    r2: float
    rmse_m: float

    def to_json(self) -> dict[str, Any]:
        return {"group": self.group, "n": self.n, "r2": self.r2, "rmse_cm": self.rmse_m / CM}


@dataclass(frozen=True, slots=True)
class Generalization:
    """One model applied to each group (participant) separately."""

    groups: tuple[GroupScore, ...]
    r2_pooled: float
    distance_sd_m: float  # mean over ΔC bins of the SD across groups of mean distance
    bins_compared: int

    def to_json(self) -> dict[str, Any]:
        return {
            "groups": [g.to_json() for g in self.groups],
            "r2_pooled": self.r2_pooled,
            "distance_sd_across_groups_cm": self.distance_sd_m / CM,
            "bins_compared": self.bins_compared,
        }


def _score(model: Fit, dc: FloatArray, d: FloatArray) -> tuple[float, float]:
    r = d - model.distance_m(dc)
    return _quality(d, float(np.dot(r, r)))


def generalization(
    model: Fit,
    sweeps: Sequence[Sweep],
    selection: Selection = DEFAULT_SELECTION,
    bin_cm: float = 0.5,
    min_per_bin: int = 5,
) -> Generalization:
    """Score ``model`` on each group's own samples and compare groups at equal ΔC.

    ΔC is binned so that the bin edges are ``bin_cm`` apart in the model's distance
    (equal-width bins in ΔC would put the whole 3–10 cm range in one or two bins). In
    each bin where at least two groups have ``min_per_bin`` samples, the SD (ddof=1)
    across groups of their mean measured distance is taken; the figure is the mean of
    those SDs, the paper's "SD in distance averaged across all capacitance measurements".
    """
    by_group: dict[str, list[Sweep]] = {}
    for s in sweeps:
        by_group.setdefault(s.group, []).append(s)
    pooled: Mapping[str, tuple[FloatArray, FloatArray]] = {
        g: selected(ss, selection) for g, ss in by_group.items()
    }
    scores = []
    for g, (dc, d) in pooled.items():
        r2, rmse = _score(model, dc, d)
        scores.append(GroupScore(g, int(d.size), r2, rmse))
    all_dc = np.concatenate([v[0] for v in pooled.values()])
    all_d = np.concatenate([v[1] for v in pooled.values()])
    r2_all = _score(model, all_dc, all_d)[0]
    sds = _binned_sd(model, pooled, bin_cm * CM, min_per_bin)
    return Generalization(
        groups=tuple(scores),
        r2_pooled=r2_all,
        distance_sd_m=float(np.mean(sds)) if sds else float("nan"),
        bins_compared=len(sds),
    )


def _binned_sd(
    model: Fit,
    pooled: Mapping[str, tuple[FloatArray, FloatArray]],
    bin_m: float,
    min_per_bin: int,
) -> list[float]:
    bins: dict[int, list[float]] = {}
    for dc, d in pooled.values():
        keys = np.floor(model.distance_m(dc) / bin_m).astype(np.int64)
        for k in np.unique(keys):
            inside = keys == k
            if int(inside.sum()) >= min_per_bin:
                bins.setdefault(int(k), []).append(float(d[inside].mean()))
    return [float(np.std(v, ddof=1)) for v in bins.values() if len(v) >= 2]
