from trialrunner.engine.control import Baseline, CapacitivePD, FixedHeight
from trialrunner.engine.params import ControllerParams, SensorModel
from trialrunner.inputs.protocol.model import ControllerSpec, SensorModelSpec

P = ControllerParams.from_spec(ControllerSpec())


def test_pd_law_matches_the_paper_first_steps() -> None:
    law = CapacitivePD(P)
    first = law.step(0.07)  # 2 cm too far: e = -0.02, no derivative on the first step
    assert abs(first.dz_m - 0.3 * -0.02) < 1e-12
    second = law.step(0.06)  # e = -0.01: 0.3*-0.01 + 0.2*(-0.01 - -0.02)
    assert abs(second.dz_m - (0.3 * -0.01 + 0.2 * 0.01)) < 1e-12
    assert second.dx_m == 0.005


def test_open_loop_keeps_height() -> None:
    step = FixedHeight(P).step(0.2)
    assert step.dz_m == 0.0 and step.dx_m == 0.005


def test_closed_loop_poles_are_stable_and_match_design_notes() -> None:
    # z_{k+1} = z_k + Kp e_k + Kd (e_k - e_{k-1}), d = z - arm: poles of
    # p^2 - (1 - Kp - Kd) p - Kd = 0 -> 0.76 and -0.26
    law = CapacitivePD(P)
    z, arm = 0.15, 0.0
    for _ in range(60):
        z += law.step(z - arm).dz_m
    assert abs(z - 0.05) < 1e-5


def test_sensor_model_contact_threshold_is_165_counts() -> None:
    m = SensorModel.from_spec(SensorModelSpec())
    assert 164 < m.contact_delta_c < 165
    assert abs(m.distance_m(0.0) - 0.18) < 0.001  # d(0) ≈ 18 cm
    assert m.distance_m(-100) == m.distance_m(-3.5)  # clipped at the floor


def test_baseline_mean_and_delta() -> None:
    b = Baseline(3)
    assert not b.add(600) and not b.add(602)
    assert b.add(604)
    assert b.value == 602
    assert b.delta_c(590) == 12
