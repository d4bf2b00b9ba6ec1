"""The simulated Touch Board against the paper's model and the real calibration sweeps.

The sweeps in data/hrl-calibration come from a later tool than the paper's (its
fit is a = 1.101 m·count, b = 6.187, not 0.8438 / 4.681), so the comparison is of
shape and character, not of constants: the same functional form fits both, the
curve falls off the same way, the far field is flat at a count or so of noise,
readings are integers, and contact saturates at a few hundred counts.
"""

from __future__ import annotations

import csv
import math
import statistics
from pathlib import Path

import numpy as np
import pytest
from sim_harness import Rig

from trialrunner.engine.params import SensorModel
from trialrunner.inputs.protocol.model import Protocol, SensorModelSpec
from trialrunner.sim.constants import DEFAULT
from trialrunner.sim.participants import sample_participant
from trialrunner.sim.sensing import CapacitanceModel, effective_gap
from trialrunner.types import CapacitanceFrame, Pose

DATA = Path(__file__).resolve().parents[1] / "data" / "hrl-calibration"


def _data_dir() -> Path:
    if not DATA.is_dir():
        pytest.fail(f"the real calibration sweeps are missing: {DATA}")
    return DATA


def fit(dc: np.ndarray, d: np.ndarray) -> tuple[float, float, float]:
    """Least-squares fit of d = a / (ΔC + b): a in closed form for each b on a grid."""
    best = (math.inf, 0.0, 0.0)
    for b in np.linspace(1.0, 15.0, 281):
        u = 1.0 / (np.maximum(dc, -3.5) + b)
        a = float((d * u).sum() / (u * u).sum())
        sse = float(((d - a * u) ** 2).sum())
        if sse < best[0]:
            best = (sse, a, float(b))
    sse, a, b = best
    r2 = 1.0 - sse / float(((d - d.mean()) ** 2).sum())
    return a, b, r2


def real_sweeps(locations: tuple[str, ...]) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for loc in locations:
        for way in ("up", "down"):
            with (_data_dir() / f"sweep_x{loc}m_{way}.csv").open() as f:
                rows = [(float(r["delta_c_counts"]), float(r["dz_m"])) for r in csv.DictReader(f)]
            dc = np.array([r[0] for r in rows])
            dz = np.array([r[1] for r in rows])
            out.append((dc, dz - dz.min()))
    return out


def sim_sweep(rig: Rig, s_along_arm: float) -> tuple[np.ndarray, np.ndarray]:
    """The calibration procedure on the sim rig: baseline, descend to ΔC > 300, rise 15 cm."""
    w = rig.world
    x = w.fist_x + s_along_arm
    top = w.fist_top + w.arm.height(s_along_arm)
    rig.move_gated(x, w.fist_y, top + 0.25)
    baseline = rig.baseline_and_tare(50)
    rig.move_gated(x, w.fist_y, top + 0.15)
    z = rig.robot.pose().z
    while True:  # descend at 1 cm/s until touching
        assert rig.frame is not None
        if baseline.delta_c(rig.frame.raw_counts) > 300:
            break
        z -= 0.001
        rig.robot.move_to(Pose((x, w.fist_y, z)))
        rig.sleep(0.1)
    rig.robot.halt()
    z_contact = rig.robot.pose().z
    samples: list[tuple[float, float]] = []

    def record(f: CapacitanceFrame) -> None:
        samples.append((baseline.delta_c(f.raw_counts), rig.robot.pose().z - z_contact))

    rig.cap.subscribe(record)
    for _ in range(150):  # rise 15 cm at 1 cm/s
        z += 0.001
        rig.robot.move_to(Pose((x, w.fist_y, z)))
        rig.sleep(0.1)
    rig.cap.unsubscribe(record)
    dc = np.array([s[0] for s in samples])
    dz = np.array([s[1] for s in samples])
    return dc, dz - dz.min()


@pytest.fixture(scope="module")
def sim_data(protocol: Protocol) -> list[tuple[np.ndarray, np.ndarray]]:
    rig = Rig(sample_participant(1, 7), protocol, 7)
    try:
        return [sim_sweep(rig, s) for s in (0.10, 0.20, 0.30, 0.40)]
    finally:
        rig.close()


def test_model_inverse_reads_back_the_distance() -> None:
    paper = SensorModel.from_spec(SensorModelSpec())
    model = CapacitanceModel()
    for d_cm in (1, 2, 3, 5, 8, 10):
        d = d_cm / 100
        est = paper.distance_m(model.delta_c(d))
        assert est == pytest.approx(d + DEFAULT.sensing.d0_m, abs=1e-9)  # d0 keeps contact finite
    assert model.delta_c(0.19) == 0.0  # beyond α/β the plate sees nothing
    assert 380 < model.delta_c(0.0) == model.delta_c(-0.01) < 450  # saturated at contact


def test_cotton_barely_changes_the_reading() -> None:
    model = CapacitanceModel()
    bare = model.delta_c(effective_gap(0.05, 0.0))
    shirt = model.delta_c(effective_gap(0.05 - 0.002, 0.002))  # same skin distance, 2 mm cotton
    assert shirt > bare  # cotton's ε_r > 1 couples a little better than air
    assert abs(shirt - bare) / bare < 0.05


def test_real_fit_reproduces_the_labs_constants() -> None:
    data = real_sweeps(("0.0", "0.1", "0.2", "0.3"))
    a, b, r2 = fit(np.concatenate([d[0] for d in data]), np.concatenate([d[1] for d in data]))
    assert a == pytest.approx(1.101, rel=0.10) and b == pytest.approx(6.187, rel=0.25)
    assert r2 > 0.9


def test_sim_sweep_fits_the_same_law_as_the_real_sweeps(
    sim_data: list[tuple[np.ndarray, np.ndarray]],
) -> None:
    body = sample_participant(1, 7).body
    dc = np.concatenate([d[0] for d in sim_data])
    dz = np.concatenate([d[1] for d in sim_data])
    a, b, r2 = fit(dc, dz)
    assert r2 > 0.9
    # the law fitted to the sim's sweeps reads distance like this person's true law
    truth = CapacitanceModel(alpha_factor=body.alpha_factor, beta_factor=body.beta_factor)
    for d in (0.02, 0.05, 0.08):
        assert a / (truth.delta_c(d) + b) == pytest.approx(d, abs=0.006)


def _mean_at(dc: np.ndarray, dz: np.ndarray, d: float) -> float:
    sel = (dz > d - 0.0025) & (dz < d + 0.0025)
    return float(dc[sel].mean())


def test_sim_curve_has_the_real_shape(sim_data: list[tuple[np.ndarray, np.ndarray]]) -> None:
    real = real_sweeps(("0.0", "0.1", "0.2", "0.3"))
    for name, data in (("real", real), ("sim", sim_data)):
        dc = np.concatenate([d[0] for d in data])
        dz = np.concatenate([d[1] for d in data])
        ratio_5_2 = _mean_at(dc, dz, 0.05) / _mean_at(dc, dz, 0.02)
        ratio_10_2 = _mean_at(dc, dz, 0.10) / _mean_at(dc, dz, 0.02)
        assert 0.25 < ratio_5_2 < 0.45, name  # the 1/d fall-off
        assert 0.05 < ratio_10_2 < 0.16, name  # ~10 cm useful range
        assert _mean_at(dc, dz, 0.135) < 3.5, name  # far field: a couple of counts at most


def test_sim_noise_and_quantization_like_the_board(
    sim_data: list[tuple[np.ndarray, np.ndarray]],
) -> None:
    real = real_sweeps(("0.0", "0.1", "0.2", "0.3"))
    for name, data in (("real", real), ("sim", sim_data)):
        for dc, dz in data:
            far = dc[dz > 0.12]
            # slow, small noise: s.d. under a count and a half (includes a little slope)
            assert 0.2 < statistics.pstdev(far.tolist()) < 1.5, name
            # integer FDAT minus one float baseline: one fractional part per sweep
            assert len({round(v % 1.0, 3) for v in dc.tolist()}) == 1, name
            steps = np.abs(np.diff(far))
            assert set(np.unique(steps[steps > 0]).round(6).tolist()) <= {1.0, 2.0}, name
        top = max(float(d[0].max()) for d in data)
        assert 300 < top < 460, name  # contact saturates at a few hundred counts
