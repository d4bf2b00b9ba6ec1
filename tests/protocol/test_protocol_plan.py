"""Planning: the paper's session order and every ordering mode, as properties."""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from trialrunner.inputs.loader import load_protocol
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import (
    PlannedTrial,
    balanced_latin_square,
    canonical_sha256,
    plan_session,
)

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
DATA = HERE / "data"


@pytest.fixture(scope="module")
def paper() -> Protocol:
    return load_protocol(REPO / "protocols" / "erickson2018-dressing.yaml").protocol


def _data(name: str) -> Protocol:
    return load_protocol(DATA / name).protocol


def _block(trials: tuple[PlannedTrial, ...], block: str) -> list[PlannedTrial]:
    return [t for t in trials if t.block == block]


# --- the paper's session -------------------------------------------------------------


@pytest.mark.parametrize("number", [1, 2, 3, 4, 9, 10])
def test_paper_session_has_the_papers_order(paper: Protocol, number: int) -> None:
    trials = plan_session(paper, f"P{number:02d}", number, seed=0).trials
    assert [t.index for t in trials] == list(range(1, len(trials) + 1))
    assert [t.kind for t in trials] == (
        ["practice"] * 4 + ["trial"] * 40 + ["demo"] * 3 + ["calibration"] * 6
    )

    practice = _block(trials, "practice")
    assert [(t.method, t.start_height_cm) for t in practice] == [
        ("open_loop", h) for h in (5, 10, 15, 20)
    ]
    assert not any(t.recorded for t in practice)

    recorded = _block(trials, "pose-error")
    assert len(recorded) == 40 and all(t.recorded for t in recorded)
    # Height blocks ascend: 10 trials at 5 cm, then 10 at 10 cm, ...
    assert [t.start_height_cm for t in recorded] == [h for h in (5, 10, 15, 20) for _ in range(10)]
    # Methods alternate within each height; even participants start with capacitive.
    first, second = ("capacitive", "open_loop") if number % 2 == 0 else ("open_loop", "capacitive")
    assert [t.method for t in recorded] == [first, second] * 20
    assert [t.repetition for t in recorded] == [
        r for _ in range(4) for r in range(1, 6) for _ in "ab"
    ]
    assert Counter((t.start_height_cm, t.method) for t in recorded) == {
        (h, m): 5 for h in (5, 10, 15, 20) for m in ("open_loop", "capacitive")
    }
    assert {t.law for t in recorded} == {"fixed_height", "capacitive_pd"}


def test_paper_demos_and_calibration(paper: Protocol) -> None:
    trials = plan_session(paper, "P01", 1, seed=0).trials
    demos = [t for t in trials if t.kind == "demo"]
    assert [(t.condition, t.garment, t.clothing) for t in demos] == [
        ("tilt", "gown", None),
        ("long-sleeve", "gown", "long_sleeve_shirt"),
        ("cardigan", "cardigan", None),
    ]
    assert all(t.method == "capacitive" and t.start_height_cm == 5 for t in demos)
    assert all(t.motion.profile == "random_tilt" and t.motion.amplitude_cm == 20 for t in demos)
    sweeps = [t for t in trials if t.kind == "calibration"]
    assert [t.location_cm for t in sweeps] == [0, 10, 20, 30, 40, 50]
    assert all(t.method is None and t.sweep is not None for t in sweeps)
    assert sweeps[0].sweep is not None and sweeps[0].sweep.rise_cm == 15


def test_paper_parameters_resolve_into_every_trial(paper: Protocol) -> None:
    for t in plan_session(paper, "P01", 1, seed=0).trials:
        assert t.safety.force_limit_n == 10
        assert (t.controller.kp, t.controller.kd, t.controller.d_desired_cm) == (0.3, 0.2, 5)
        assert t.controller.rate_hz == 10 and t.controller.step_along_arm_cm == 0.5
        assert (t.sensor_model.alpha_cm, t.sensor_model.beta_counts) == (84.38, 4.681)
        assert t.repeat.max_attempts == 3


# --- purity, seed and hash --------------------------------------------------------------


def test_plan_is_a_pure_function_and_carries_seed_and_hash(paper: Protocol) -> None:
    a = plan_session(paper, "P02", 2, seed=7)
    b = plan_session(paper, "P02", 2, seed=7)
    assert a == b
    assert a.seed == 7 and a.protocol_sha256 == canonical_sha256(paper)
    assert len(a.protocol_sha256) == 64


def test_hash_ignores_formatting_but_not_content(tmp_path: Path) -> None:
    text = (REPO / "protocols" / "smoke.yaml").read_text()
    plain = tmp_path / "a.yaml"
    plain.write_text(text)
    reformatted = tmp_path / "b.yaml"
    reformatted.write_text("# another comment\n" + text.replace("[5, 15]", "[5,   15]"))
    changed = tmp_path / "c.yaml"
    changed.write_text(text.replace("[5, 15]", "[5, 16]"))
    sha = load_protocol(plain).sha256
    assert load_protocol(reformatted).sha256 == sha
    assert load_protocol(changed).sha256 != sha


# --- ordering modes ----------------------------------------------------------------------


def _with_order(order: dict[str, object], **block: object) -> Protocol:
    spec: dict[str, object] = {
        "id": "b",
        "kind": "trial",
        "methods": ["open_loop", "capacitive"],
        "start_heights_cm": [5, 10, 15],
        "repetitions": 2,
        "garment": "gown",
        "order": order,
    }
    spec.update(block)
    return Protocol.model_validate(
        {
            "format": "trialrunner.protocol/1",
            "study": {
                "id": "s",
                "title": "t",
                "version": "1",
                "approval": "a",
                "consent_form_version": "1",
            },
            "methods": {
                "open_loop": {"law": "fixed_height"},
                "capacitive": {"law": "capacitive_pd"},
                "soft": {"law": "capacitive_pd", "controller": {"kp": 0.1}},
                "hard": {"law": "capacitive_pd", "controller": {"kp": 0.5}},
            },
            "garments": {"gown": {"sleeve_length_cm": 25, "opening_width_cm": 20}},
            "blocks": [spec],
        }
    )


def _cells(p: Protocol, number: int, seed: int = 0) -> list[tuple[float, str | None, int]]:
    return [
        (t.start_height_cm, t.method, t.repetition)
        for t in plan_session(p, "X", number, seed).trials
    ]


def test_fixed_order_interleaves_or_blocks_methods() -> None:
    interleaved = _cells(_with_order({"mode": "fixed"}), 1)
    assert interleaved[:4] == [
        (5, "open_loop", 1),
        (5, "capacitive", 1),
        (5, "open_loop", 2),
        (5, "capacitive", 2),
    ]
    blocked = _cells(_with_order({"mode": "fixed", "methods_first": True}), 1)
    assert blocked[:4] == [
        (5, "open_loop", 1),
        (5, "open_loop", 2),
        (5, "capacitive", 1),
        (5, "capacitive", 2),
    ]
    # Fixed means fixed: the participant's number changes nothing.
    assert _cells(_with_order({"mode": "fixed"}), 2) == interleaved


@pytest.mark.parametrize("leader", ["open_loop", "capacitive"])
def test_alternate_parity_rule(leader: str) -> None:
    p = _with_order({"mode": "alternate", "even_leads": leader})
    other = "capacitive" if leader == "open_loop" else "open_loop"
    for number in range(1, 9):
        methods = [m for _, m, _ in _cells(p, number)]
        lead = leader if number % 2 == 0 else other
        follow = other if lead == leader else leader
        assert methods == [lead, follow] * 6, number


def test_alternate_without_leader_keeps_listed_order_for_everyone() -> None:
    p = _with_order({"mode": "alternate"})
    assert _cells(p, 1) == _cells(p, 2)
    assert [m for _, m, _ in _cells(p, 2)][:2] == ["open_loop", "capacitive"]


def test_alternate_with_three_methods_rotates_the_leader() -> None:
    p = _with_order(
        {"mode": "alternate", "even_leads": "soft"}, methods=["open_loop", "soft", "hard"]
    )
    assert [m for _, m, _ in _cells(p, 2)][:3] == ["soft", "hard", "open_loop"]
    assert [m for _, m, _ in _cells(p, 3)][:3] == ["hard", "open_loop", "soft"]


@pytest.mark.parametrize("within", ["height", "block"])
def test_randomized_is_a_permutation_deterministic_per_seed(within: str) -> None:
    p = _with_order({"mode": "randomized", "within": within})
    full = sorted(_cells(_with_order({"mode": "fixed"}), 1))
    orders = {tuple(_cells(p, 1, seed)) for seed in range(6)}
    for order in orders:
        assert sorted(order) == full  # nothing lost, nothing doubled
    assert len(orders) > 1  # different seeds give different orders
    assert _cells(p, 1, seed=3) == _cells(p, 1, seed=3)
    assert _cells(p, 1, seed=3) == _cells(p, 5, seed=3)  # the seed decides, not the number
    if within == "height":
        for order in orders:
            assert [h for h, _, _ in order] == [5] * 4 + [10] * 4 + [15] * 4


def test_randomized_plan_records_its_seed() -> None:
    p = _with_order({"mode": "randomized"})
    assert plan_session(p, "X", 1, seed=12345).seed == 12345


@pytest.mark.parametrize("n", [2, 3, 4, 5, 6, 7])
def test_balanced_latin_square_properties(n: int) -> None:
    rows = balanced_latin_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))  # each row a permutation
    for square in (rows[:n], rows[n:]) if n % 2 else (rows,):
        for col in range(n):
            assert sorted(r[col] for r in square) == list(range(n))  # Latin columns
    # Balanced: every ordered pair of distinct levels is adjacent equally often.
    pairs = Counter((a, b) for row in rows for a, b in itertools.pairwise(row))
    assert set(pairs) == {(a, b) for a in range(n) for b in range(n) if a != b}
    assert len(set(pairs.values())) == 1


def test_counterbalanced_methods_follow_the_square_rows() -> None:
    methods = ["open_loop", "soft", "hard"]
    p = _with_order({"mode": "counterbalanced", "factor": "method"}, methods=methods)
    rows = balanced_latin_square(3)
    seen = []
    for number in range(1, 7):
        trials = _cells(p, number)
        at_5 = [m for h, m, _ in trials if h == 5]
        order = list(dict.fromkeys(at_5))
        assert order == [methods[i] for i in rows[number - 1]]
        assert at_5 == [m for m in order for _ in range(2)]  # repetitions of a method together
        seen.append(tuple(order))
    assert len(set(seen)) == 6  # six participants, six different orders
    assert _cells(p, 7) == _cells(p, 1)  # the square repeats


def test_counterbalanced_heights() -> None:
    p = _with_order(
        {"mode": "counterbalanced", "factor": "height"}, start_heights_cm=[5, 10, 15, 20]
    )
    rows = balanced_latin_square(4)
    for number in range(1, 5):
        heights = list(dict.fromkeys(h for h, _, _ in _cells(p, number)))
        assert heights == [[5, 10, 15, 20][i] for i in rows[number - 1]]


def test_method_controller_override_reaches_the_trial() -> None:
    p = _with_order({"mode": "fixed"}, methods=["capacitive", "soft"])
    trials = plan_session(p, "X", 1, 0).trials
    kp = {t.method: t.controller.kp for t in trials}
    assert kp == {"capacitive": 0.3, "soft": 0.1}
    soft = next(t for t in trials if t.method == "soft")
    assert soft.controller.kd == 0.2  # only the written field is overridden


def test_block_overrides_do_not_reset_study_values() -> None:
    p = _data("smock-randomized.yaml")
    trials = plan_session(p, "X", 1, 0).trials
    assert {t.safety.force_limit_n for t in _block(trials, "shuffled")} == {6}
    latin = _block(trials, "heights-latin")
    assert {t.safety.force_limit_n for t in latin} == {5}
    assert {t.safety.stale_ft_s for t in latin} == {0.1}


ORDERS = [
    {"mode": "fixed"},
    {"mode": "fixed", "methods_first": True},
    {"mode": "alternate"},
    {"mode": "alternate", "even_leads": "capacitive"},
    {"mode": "randomized", "within": "height"},
    {"mode": "randomized", "within": "block"},
    {"mode": "counterbalanced", "factor": "method"},
    {"mode": "counterbalanced", "factor": "height"},
]


@settings(max_examples=60, deadline=None)
@given(
    order=st.sampled_from(ORDERS),
    heights=st.lists(
        st.sampled_from([2.0, 5.0, 7.5, 10.0, 15.0, 20.0]), min_size=1, max_size=5, unique=True
    ),
    extra=st.lists(st.sampled_from(["open_loop", "soft", "hard"]), max_size=3, unique=True),
    reps=st.integers(1, 4),
    number=st.integers(1, 500),
    seed=st.integers(0, 2**63 - 1),
)
def test_every_order_runs_each_cell_exactly_once(
    order: dict[str, object],
    heights: list[float],
    extra: list[str],
    reps: int,
    number: int,
    seed: int,
) -> None:
    assume(extra or "even_leads" not in order)  # alternating needs two methods (tested above)
    methods = ["capacitive", *extra]
    p = _with_order(order, methods=methods, start_heights_cm=heights, repetitions=reps)
    plan = plan_session(p, "X", number, seed)
    cells = Counter((t.start_height_cm, t.method, t.repetition) for t in plan.trials)
    assert cells == Counter(
        {(h, m, r): 1 for h in heights for m in methods for r in range(1, reps + 1)}
    )
    assert [t.index for t in plan.trials] == list(range(1, len(plan.trials) + 1))
    assert plan == plan_session(p, "X", number, seed)


def test_alternating_a_single_method_is_refused() -> None:
    with pytest.raises(ValueError, match="alternating needs at least two methods"):
        _with_order({"mode": "alternate", "even_leads": "capacitive"}, methods=["capacitive"])


def test_editing_one_block_does_not_reshuffle_another() -> None:
    p = _data("smock-randomized.yaml")
    data = p.model_dump(mode="json", exclude_unset=True)
    data["blocks"][1]["start_heights_cm"] = [4, 8]
    edited = Protocol.model_validate(data)
    before = _block(plan_session(p, "X", 1, 42).trials, "shuffled")
    after = _block(plan_session(edited, "X", 1, 42).trials, "shuffled")
    assert [(t.start_height_cm, t.method, t.repetition) for t in before] == [
        (t.start_height_cm, t.method, t.repetition) for t in after
    ]
