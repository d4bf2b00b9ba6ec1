"""The sensor-model fit, on the lab's real sweeps and on recorded (MCAP) sweeps."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.analysis.mcapfix import pose_msg, write_mcap
from trialrunner.analysis.calibration import (
    DEFAULT_SELECTION,
    LAB_SELECTION,
    CalibrationError,
    Sweep,
    fit_arrays,
    fit_sweeps,
    generalization,
)
from trialrunner.analysis.sweeps import load_csv_sweeps, load_recorded_sweep
from trialrunner.cli import main
from trialrunner.errors import InputError

DATA = Path(__file__).resolve().parent.parent / "data" / "hrl-calibration"
LAB_FILES = [
    DATA / f"sweep_x{x}m_{d}.csv" for x in ("0.0", "0.1", "0.2", "0.3") for d in ("up", "down")
]


def test_lab_reference_result_is_reproduced() -> None:
    # README: a = 1.101 m·count, b = 6.187 from x0.0–x0.3, both directions, dz shifted
    # by its pooled minimum, every sample. The lab published 4 significant figures,
    # so the tolerance is half a unit of the last digit: |Δa| ≤ 0.0005, |Δb| ≤ 0.0005.
    fit = fit_sweeps(load_csv_sweeps(LAB_FILES), LAB_SELECTION)
    assert abs(fit.alpha_m - 1.101) <= 0.0005
    assert abs(fit.beta_counts - 6.187) <= 0.0005
    assert fit.n == sum(p.read_text().count("\n") - 1 for p in LAB_FILES)
    assert 0.96 < fit.r2 < 0.97  # the paper's tool: 0.969 on a comparable sweep


def _sse(dc: np.ndarray, d: np.ndarray, a: float, b: float) -> float:
    return float(np.sum((d - a / (dc + b)) ** 2))


def test_fit_is_a_least_squares_minimum_on_real_data() -> None:
    sweeps = load_csv_sweeps(LAB_FILES)
    fit = fit_sweeps(sweeps, DEFAULT_SELECTION)
    dc = np.concatenate([s.delta_c for s in sweeps])
    d = np.concatenate([s.distance_m for s in sweeps])
    keep = (dc <= 300) & (d <= 0.10)
    dc, d = dc[keep], d[keep]
    best = _sse(dc, d, fit.alpha_m, fit.beta_counts)
    for da, db in [(1.001, 1), (0.999, 1), (1, 1.001), (1, 0.999), (1.001, 1.001)]:
        assert _sse(dc, d, fit.alpha_m * da, fit.beta_counts * db) > best
    rmse = np.sqrt(best / d.size)
    assert fit.rmse_m == pytest.approx(rmse, rel=1e-9)
    r2 = 1 - best / np.sum((d - d.mean()) ** 2)
    assert fit.r2 == pytest.approx(r2, rel=1e-9)
    assert fit.n == d.size


def test_default_selection_drops_contact_and_out_of_range_samples() -> None:
    fit = fit_sweeps(load_csv_sweeps(LAB_FILES))
    assert fit.delta_c_range_counts[1] <= 300.0
    assert fit.distance_range_m[1] <= 0.10
    assert fit.r2 > 0.98  # inside the sensing range the model fits much better


@pytest.mark.parametrize(("alpha", "beta"), [(0.8438, 4.681), (1.101, 6.187), (0.5, 0.2)])
def test_fit_recovers_known_parameters(alpha: float, beta: float) -> None:
    rng = np.random.default_rng(7)
    dc = rng.uniform(-0.15, 300.0, 2000)
    d = alpha / (dc + beta) + rng.normal(0, 1e-4, dc.size)
    a, b, _ = fit_arrays(dc, d)
    assert a == pytest.approx(alpha, rel=2e-3)
    assert b == pytest.approx(beta, rel=2e-3, abs=2e-3)


@pytest.mark.parametrize(
    ("dc", "d", "why"),
    [
        ([1.0, 2.0], [0.1, 0.05], "at least 3"),
        ([5.0, 5.0, 5.0], [0.1, 0.05, 0.02], "does not vary"),
        ([1.0, 10.0, 100.0], [0.01, 0.05, 0.1], "inverted"),
    ],
)
def test_fit_refuses_data_that_cannot_determine_the_model(
    dc: list[float], d: list[float], why: str
) -> None:
    with pytest.raises(CalibrationError, match=why):
        fit_arrays(np.array(dc), np.array(d))


def _sweep(group: str, dc: np.ndarray, d: np.ndarray) -> Sweep:
    return Sweep(source=group, group=group, delta_c=dc, distance_m=d)


def test_generalization_scores_each_group_and_measures_spread() -> None:
    real = load_csv_sweeps([DATA / "sweep_x0.0m_up.csv"])[0]
    fit = fit_sweeps([real])
    pair = [
        _sweep("p1", real.delta_c, real.distance_m),
        _sweep("p2", real.delta_c, real.distance_m),
    ]
    same = generalization(fit, pair)
    assert same.distance_sd_m == pytest.approx(0.0, abs=1e-12)
    assert same.bins_compared > 10
    shifted = generalization(
        fit,
        [
            _sweep("p1", real.delta_c, real.distance_m),
            _sweep("p2", real.delta_c, real.distance_m + 0.01),
        ],
        LAB_SELECTION,  # every sample, so the shift changes no selection
    )
    # Two groups 1 cm apart at every ΔC: sample SD = 1 cm / sqrt(2).
    assert shifted.distance_sd_m == pytest.approx(0.01 / np.sqrt(2), rel=1e-9)
    p2 = next(g for g in shifted.groups if g.group == "p2")
    d = real.distance_m + 0.01
    r = d - fit.distance_m(real.delta_c)
    assert p2.r2 == pytest.approx(1 - np.sum(r**2) / np.sum((d - d.mean()) ** 2), rel=1e-9)


def test_one_model_generalizes_along_the_forearm_not_to_the_shoulder() -> None:
    # The real sweeps: a fit on x0.0–x0.3 scores well near the hand and poorly at
    # x0.5 m (the lab, too, left x0.4 and x0.5 out of its fit).
    fit = fit_sweeps(load_csv_sweeps(LAB_FILES))
    gen = generalization(fit, load_csv_sweeps(sorted(DATA.glob("*.csv"))))
    r2 = {g.group: g.r2 for g in gen.groups}
    assert min(r2[f"sweep_x{x}m_up"] for x in ("0.0", "0.1", "0.2")) > 0.97
    assert r2["sweep_x0.5m_up"] < 0.6


def test_csv_errors_name_file_line_and_column(tmp_path: Path) -> None:
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,delta_c_counts,dz_m\n0,1.0,0.1\n0.01,x,0.1\n0.02,2.0,0.05\n")
    with pytest.raises(InputError) as info:
        load_csv_sweeps([bad])
    assert str(info.value).startswith(f"{bad}:3:") and "delta_c_counts" in str(info.value)
    nocol = tmp_path / "nocol.csv"
    nocol.write_text("time_s,delta_c_counts\n0,1\n")
    with pytest.raises(InputError, match="dz_m: missing column"):
        load_csv_sweeps([nocol])


def _recorded_sweep(
    path: Path, participant: str, shift_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """A recorded sweep built from a real one: descend (down file reversed), rise, descend.

    Returns the (ΔC, ee z) samples the file holds at capacitance frame times.
    """
    up = np.genfromtxt(DATA / "sweep_x0.1m_up.csv", delimiter=",", names=True)
    down = np.genfromtxt(DATA / "sweep_x0.1m_down.csv", delimiter=",", names=True)
    dc = np.concatenate([down["delta_c_counts"], up["delta_c_counts"], down["delta_c_counts"]])
    z = np.concatenate([down["ee_z_m"][::-1] * 0 + down["ee_z_m"], up["ee_z_m"], down["ee_z_m"]])
    dc[: len(down)] = down["delta_c_counts"][::-1]
    z[: len(down)] = down["ee_z_m"][::-1]
    z = z + shift_m
    spec = {"kind": "calibration", "index": 50, "sweep": {"contact_delta_c_counts": 300.0}}
    msgs = [("/trial", 0, {"marker": "start", "index": 50, "attempt": 1, "spec": spec})]
    for i, (c, h) in enumerate(zip(dc, z, strict=True)):
        t = 1_000_000 + i * 10_000_000
        msgs.append(("/ee_pose", t, pose_msg(t, 0.6, -0.5, float(h))))
        msgs.append(
            (
                "/capacitance",
                t,
                {
                    "raw_counts": 600 - c,
                    "baseline_counts": 600.0,
                    "delta_c": float(c),
                    "distance_m": 0.0,
                },
            )
        )
    write_mcap(path, msgs, {"participant": {"id": participant, "number": "1"}})
    return dc, z


def test_recorded_sweep_distance_is_height_above_first_contact(tmp_path: Path) -> None:
    path = tmp_path / "trial-050-a1.mcap"
    dc, z = _recorded_sweep(path, "P07")
    sweep = load_recorded_sweep(path)
    first = int(np.flatnonzero(dc > 300)[0])
    assert sweep.group == "P07"
    np.testing.assert_allclose(sweep.delta_c, dc)
    np.testing.assert_allclose(sweep.distance_m, z - z[first], atol=1e-12)
    fit = fit_sweeps([sweep])
    assert 0.9 < fit.alpha_m < 1.3 and fit.r2 > 0.97


def test_recorded_sweep_must_be_a_calibration(tmp_path: Path) -> None:
    path = tmp_path / "trial-001-a1.mcap"
    write_mcap(
        path,
        [("/trial", 0, {"marker": "start", "index": 1, "attempt": 1, "spec": {"kind": "trial"}})],
    )
    with pytest.raises(InputError, match="not a calibration sweep"):
        load_recorded_sweep(path)


def test_cli_fit_json_over_csv_and_mcap(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    for p in ("P01", "P02"):
        _recorded_sweep(tmp_path / f"{p}.mcap", p, shift_m=0.05)
    code = main(
        ["calibrate", "fit", str(tmp_path / "P01.mcap"), str(tmp_path / "P02.mcap"), "--json"]
    )
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"alpha_cm", "beta_counts", "r2", "rmse_cm", "n"} <= doc.keys()
    groups = {g["group"] for g in doc["generalization"]["groups"]}
    assert groups == {"P01", "P02"}
    assert doc["generalization"]["distance_sd_across_groups_cm"] == pytest.approx(0.0, abs=1e-9)


def test_cli_bad_input_exits_2_without_traceback(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["calibrate", "fit", str(tmp_path / "missing.csv")]) == 2
    err = capsys.readouterr().err
    assert "no such file" in err and "Traceback" not in err


def test_an_unfinished_recorded_sweep_is_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "trial-050-a1.mcap"
    spec = {"kind": "calibration", "sweep": {"contact_delta_c_counts": 300.0}}
    write_mcap(
        path,
        [
            ("/trial", 0, {"marker": "start", "index": 50, "attempt": 1, "spec": spec}),
            (
                "/trial",
                10,
                {
                    "marker": "end",
                    "index": 50,
                    "attempt": 1,
                    "spec": spec,
                    "outcome": "fault",
                    "stop_reason": "force_limit",
                },
            ),
        ],
    )
    with pytest.raises(
        InputError, match=r"did not complete \(outcome fault, stop reason force_limit\)"
    ):
        load_recorded_sweep(path)
