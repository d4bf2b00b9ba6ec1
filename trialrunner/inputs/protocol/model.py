"""The protocol language (formats ``trialrunner.protocol/1``, ``/2`` and ``/2.1``).

Format ``/2`` is ``/1`` plus factors and conditions over any trial parameter
(``factors.py``), participant measures (``measures.py``), steps that are not trials
(instructions, breaks, questionnaires), the study design and stopping rules
(``design.py``), and the simulator's answers in the protocol's outcome vocabulary.
Format ``/2.1`` adds groups of blocks counterbalanced as units and the order of
sessions (``design.py``), an outcome question per block, declared levels of
variables, a ``repetitions`` column in conditions, participant measurements as
values (``participant.forearm_length_cm``) and response models for simulated
answers. Older files are read unchanged (and hash as before); a newer format's
fields are refused in them with the format to write. No value is ever coerced.

A protocol says *what* is done in a study: blocks of trials, their conditions and
order, and the controller, safety and sensor-model parameters. Lengths are in cm
and times in s in the file (each field names its unit); ``params.py`` converts
them to SI once, at the boundary.

Study-level ``controller``, ``safety`` and ``sensor_model`` are defaults; a block
(and a method) may override any of their fields. Only the fields written in the
override count (pydantic's ``model_fields_set``), so an override never resets a
study-level value to the built-in default by accident.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable, Sequence
from typing import Annotated, Literal, TypeVar

from pydantic import Field, StrictBool, field_validator, model_validator

from trialrunner.errors import TrialrunnerError
from trialrunner.inputs.bounds import (
    DurationS,
    LengthCm,
    Paragraph,
    PositionCm,
    RateHz,
    ShortText,
    SpeedCmS,
    Text,
    TextBound,
)
from trialrunner.inputs.participant import PARTICIPANT_VALUES
from trialrunner.inputs.protocol.design import Design, StoppingRule
from trialrunner.inputs.protocol.factors import (
    PARAMETERS,
    Level,
    LevelValue,
    safe_relative,
    unit_of,
)
from trialrunner.inputs.protocol.measures import Measure
from trialrunner.inputs.strict import Listed, Strict
from trialrunner.types import StopReason

FORMAT = "trialrunner.protocol/1"
FORMAT_2 = "trialrunner.protocol/2"
FORMAT_21 = "trialrunner.protocol/2.1"
FORMATS = (FORMAT, FORMAT_2, FORMAT_21)
# The column of a conditions table that says how often its row runs (format /2.1).
REPETITIONS_COLUMN = "repetitions"
PARTICIPANT_PREFIX = "participant."
SLUG_PATTERN = r"^[a-z0-9][a-z0-9_-]*$"
# What a pattern means, for error messages (a regex is no help to a protocol author).
PATTERN_HELP = {
    SLUG_PATTERN: "lower-case letters, digits, '-' and '_', starting with a letter or digit "
    "(at most 64)",
}

Slug = Annotated[
    str,
    Field(
        pattern=SLUG_PATTERN,
        max_length=64,
        description="lower-case letters, digits, '-' and '_'",
    ),
]
PositiveCm = Annotated[LengthCm, Field(ge=0.1, le=500)]
# Outcomes the engine itself assigns; answers to the outcome question may not use them.
RESERVED_OUTCOMES = frozenset({"aborted", "fault", "interrupted", "completed"})

FieldPath = tuple[str | int, ...]
OptionalText = Annotated[str, TextBound(0, 200)]  # a one-line title that may be left out


class FieldErrors(TrialrunnerError, ValueError):
    """Validation problems found by a model validator, each at a path inside the model.

    pydantic reports a model validator's error at the model itself; the file loader
    reads ``items`` (kept in the error's context) to point at the exact field instead.
    """

    def __init__(self, items: Sequence[tuple[FieldPath, str]]) -> None:
        self.items = list(items)
        super().__init__("; ".join(f"{_dotted(p)}: {m}" if p else m for p, m in self.items))


def _dotted(path: FieldPath) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


def _raise_if(items: list[tuple[FieldPath, str]]) -> None:
    if items:
        raise FieldErrors(items)


def _repeated(values: Sequence[object]) -> list[int]:
    """Indices of values that already appeared earlier in the sequence."""
    return [i for i, v in enumerate(values) if v in values[:i]]


class StudyInfo(Strict):
    id: Slug = Field(description="Stable identifier of the study; names its data folder.")
    title: Text = Field(description="Human-readable title.")
    version: ShortText = Field(description="Version of this protocol (e.g. '1.0.0').")
    approval: Text = Field(
        min_length=1, description="Ethics/IRB approval reference under which trials run."
    )
    consent_form_version: ShortText = Field(
        min_length=1,
        description="Consent form version a participant must have signed to take part.",
    )
    arm: Literal["right", "left"] = Field("right", description="Which arm is dressed.")
    description: Paragraph = Field("", description="Free text for researchers (no personal data).")


class SensorModelSpec(Strict):
    """d(ΔC) = alpha / (ΔC + beta): distance (cm) from the baseline-corrected reading."""

    alpha_cm: float = Field(84.38, gt=0, description="alpha of d = alpha/(ΔC+beta), in cm·count.")
    beta_counts: float = Field(4.681, gt=0, description="beta of d = alpha/(ΔC+beta), in counts.")
    delta_c_floor_counts: float = Field(
        -3.5, le=0, description="ΔC is clipped below at this value (counts); must stay > -beta."
    )
    contact_distance_cm: float = Field(
        0.5, gt=0, le=5, description="Estimated distance below which the plate touches the arm."
    )
    range_cm: LengthCm = Field(10.0, ge=0.1, le=100, description="Useful sensing range (cm).")
    baseline_samples: int = Field(
        50, ge=5, le=10000, description="Frames averaged for the baseline with nothing under it."
    )

    @model_validator(mode="after")
    def _floor_above_pole(self) -> SensorModelSpec:
        # An override that writes only one of the two is checked once merged (see
        # Protocol._references and loader.check_against_rig): against the built-in
        # default of the other it could be refused, or passed, wrongly.
        if len({"delta_c_floor_counts", "beta_counts"} & self.model_fields_set) != 1:
            _raise_if(self.pole_problems())
        return self

    def pole_problems(self) -> list[tuple[FieldPath, str]]:
        """The clip must stay above the model's pole at ΔC = -beta."""
        if self.delta_c_floor_counts > -self.beta_counts:
            return []
        return [
            (
                ("delta_c_floor_counts",),
                f"must be greater than -beta_counts ({-self.beta_counts:g}), "
                "or the distance would be infinite",
            )
        ]


class ControllerSpec(Strict):
    rate_hz: RateHz = Field(10.0, ge=1, le=1000, description="Control loop rate (Hz).")
    step_along_arm_cm: LengthCm = Field(
        0.5, ge=0.01, le=5, description="Distance moved along the arm (x) per control step (cm)."
    )
    kp: float = Field(0.3, ge=0, le=5, description="Proportional gain of the PD law (per step).")
    kd: float = Field(0.2, ge=0, le=5, description="Derivative gain of the PD law (per step).")
    d_desired_cm: LengthCm = Field(
        5.0, ge=0.1, le=50, description="Distance to keep between plate and arm (cm)."
    )
    settling_s: DurationS = Field(
        1.0, ge=0, le=60, description="Time after the start excluded from tracking metrics (s)."
    )


class WorkspaceSpec(Strict):
    """Bounds on the end effector relative to the trial's start pose (cm)."""

    x_min_cm: float = Field(-5.0, le=0, description="Lowest x (along the arm) allowed (cm).")
    x_max_cm: PositionCm = Field(100.0, gt=0, description="Highest x (toward the shoulder) (cm).")
    y_abs_max_cm: PositionCm = Field(
        10.0, gt=0, description="Largest sideways offset allowed (cm)."
    )
    z_min_cm: float = Field(-30.0, lt=0, description="Lowest z below the start pose (cm).")
    z_max_cm: PositionCm = Field(30.0, gt=0, description="Highest z above the start pose (cm).")


class SafetySpec(Strict):
    force_limit_n: float = Field(
        10.0,
        gt=0,
        le=100,
        description="Halt when |F| of the tared force exceeds it (N).",
    )
    stale_ft_s: DurationS = Field(
        0.1,
        ge=0.001,
        le=5,
        description="Fault if no force/torque sample arrives for this long (s).",
    )
    stale_capacitance_s: DurationS = Field(
        0.25, ge=0.001, le=5, description="Fault if no capacitance frame arrives for this long (s)."
    )
    max_z_step_cm: LengthCm = Field(
        2.0, ge=0.01, le=10, description="Largest vertical move one command may make (cm)."
    )
    workspace: WorkspaceSpec = Field(
        default_factory=WorkspaceSpec,
        description="Bounds on the end effector relative to the trial's start pose.",
    )


class MethodSpec(Strict):
    law: Literal["fixed_height", "capacitive_pd"] = Field(
        description="Control law: keep z fixed (open loop) or track the arm with the PD law."
    )
    description: Paragraph = Field("", description="What the method is, for researchers.")
    controller: ControllerSpec | None = Field(
        None, description="Overrides of the controller settings for this method."
    )


class GarmentSpec(Strict):
    description: Paragraph = Field("", description="What the garment is (e.g. 'hospital gown').")
    sleeve_length_cm: PositiveCm = Field(description="Length of the sleeve (cm).")
    opening_width_cm: PositiveCm = Field(
        description="Height of the sleeve opening as held by the robot (cm)."
    )


class ClothingSpec(Strict):
    description: Paragraph = Field("", description="What is worn under the garment.")
    thickness_cm: float = Field(0.2, ge=0, le=5, description="Fabric thickness over the arm (cm).")


class MotionSpec(Strict):
    """How the participant moves the arm during a trial."""

    profile: Literal["static", "random_tilt", "scripted"] = Field(
        "static",
        description="static: the arm is held still; random_tilt: the participant tilts it "
        "freely within amplitude_cm; scripted: the hand follows waypoints (simulation).",
    )
    amplitude_cm: float = Field(
        0.0, ge=0, le=50, description="Largest vertical excursion of the hand (cm)."
    )
    max_speed_cm_s: SpeedCmS = Field(
        5.0, ge=0.01, le=50, description="Largest vertical speed of the hand (cm/s)."
    )
    waypoints: list[Annotated[tuple[float, float], Listed]] = Field(
        default_factory=list,
        description="scripted only: (time_s, hand_offset_cm) pairs, time ascending.",
    )

    @model_validator(mode="after")
    def _check_profile(self) -> MotionSpec:
        if self.profile == "random_tilt" and self.amplitude_cm <= 0:
            raise FieldErrors([(("amplitude_cm",), "profile random_tilt needs amplitude_cm > 0")])
        if self.profile == "scripted":
            if len(self.waypoints) < 2:
                raise FieldErrors([(("waypoints",), "scripted motion needs at least two")])
            times = [t for t, _ in self.waypoints]
            _raise_if(
                [
                    (("waypoints", i + 1, 0), f"time {b} s is not after the previous ({a} s)")
                    for i, (a, b) in enumerate(itertools.pairwise(times))
                    if b <= a
                ]
            )
        elif self.waypoints:
            raise FieldErrors(
                [
                    (
                        ("waypoints",),
                        f"only used with profile 'scripted', not {self.profile!r}",
                    )
                ]
            )
        return self


class FixedOrder(Strict):
    """Heights in the order listed; within each height, repetitions of each method in turn."""

    mode: Literal["fixed"] = Field("fixed", description="Selects this ordering.")
    methods_first: StrictBool = Field(
        False,
        description="True: all repetitions of one method before the next (m1 m1 m2 m2); "
        "False: one of each method per repetition (m1 m2 m1 m2).",
    )


class AlternateOrder(Strict):
    """Methods alternate within each height; which leads may flip with participant parity."""

    mode: Literal["alternate"] = Field("alternate", description="Selects this ordering.")
    even_leads: str | None = Field(
        None,
        description="Method that comes first for even-numbered participants; odd-numbered "
        "ones start with the next method. None: the listed order for everyone.",
    )


class RandomizedOrder(Strict):
    """Trials shuffled with the plan's seed (recorded in the plan)."""

    mode: Literal["randomized"] = Field("randomized", description="Selects this ordering.")
    within: Literal["block", "height"] = Field(
        "height", description="Shuffle within each height ('height') or across the block."
    )


class CounterbalancedOrder(Strict):
    """Levels of one factor ordered by a balanced Latin square row chosen by participant number."""

    mode: Literal["counterbalanced"] = Field(
        "counterbalanced", description="Selects this ordering."
    )
    factor: Literal["method", "height"] = Field(
        "method", description="Which factor's order the Latin square sets."
    )


Order = Annotated[
    FixedOrder | AlternateOrder | RandomizedOrder | CounterbalancedOrder,
    Field(discriminator="mode"),
]


class RepeatPolicy(Strict):
    when: list[str] = Field(
        default_factory=lambda: ["aborted", "fault", "interrupted"],
        description="Outcomes after which the trial is attempted again.",
    )
    max_attempts: int = Field(3, ge=1, le=20, description="Attempts per planned trial at most.")


class Answer(Strict):
    key: str = Field(min_length=1, max_length=1, description="The one key the operator presses.")
    outcome: Slug = Field(description="Outcome recorded for this answer.")
    label: Text = Field(description="What the operator reads.")
    success: StrictBool = Field(False, description="Whether this answer counts as a success.")

    @field_validator("outcome")
    @classmethod
    def _not_reserved(cls, v: str) -> str:
        if v in RESERVED_OUTCOMES:
            raise ValueError(f"{v!r} is assigned by the engine; choose another outcome name")
        return v


class OutcomeQuestion(Strict):
    prompt: Text = Field(description="Question asked after each trial.")
    answers: list[Answer] = Field(
        min_length=2, description="The answers the operator chooses from (one key each)."
    )
    from_simulation: dict[Literal["success", "caught", "missed"], Slug] | None = Field(
        None,
        description="/2: the answer a dry run records for each physical result of the "
        "simulator (default: the answer of the same name, where every one exists).",
    )

    @model_validator(mode="after")
    def _unique(self) -> OutcomeQuestion:
        items: list[tuple[FieldPath, str]] = []
        for attr in ("key", "outcome"):
            seen = [getattr(a, attr) for a in self.answers]
            items += [
                (("answers", i, attr), f"{seen[i]!r} is already used by an earlier answer")
                for i in _repeated(seen)
            ]
        if not any(a.success for a in self.answers):
            items.append((("answers",), "no answer has success: true; mark the successful one"))
        known = [a.outcome for a in self.answers]
        items += [
            (("from_simulation", k), f"{v!r} is not an answer's outcome; known: {', '.join(known)}")
            for k, v in (self.from_simulation or {}).items()
            if v not in known
        ]
        _raise_if(items)
        return self

    def simulated(self, physical: str) -> str | None:
        """The protocol's outcome for the simulator's physical result (None: unmapped)."""
        if self.from_simulation is not None:
            table = {str(k): v for k, v in self.from_simulation.items()}
            mapped = table.get(physical)
            return mapped
        return physical if physical in {a.outcome for a in self.answers} else None

    def success_outcomes(self) -> frozenset[str]:
        return frozenset(a.outcome for a in self.answers if a.success)

    def outcome_words(self) -> list[str]:
        """Its answers' outcomes and the ones the engine assigns."""
        return [a.outcome for a in self.answers] + sorted(RESERVED_OUTCOMES)


def _default_question() -> OutcomeQuestion:
    return OutcomeQuestion(
        prompt="Are the arm and shoulder both in the sleeve?",
        answers=[
            Answer(key="s", outcome="success", label="yes, arm and shoulder in", success=True),
            Answer(key="c", outcome="caught", label="no, fist caught on the sleeve"),
            Answer(key="m", outcome="missed", label="no, the sleeve missed the arm"),
        ],
    )


class BlockBase(Strict):
    id: Slug = Field(description="Unique block identifier.")
    title: OptionalText = Field("", description="Shown to the operator as the block starts.")
    instructions: Paragraph = Field("", description="Shown to the operator before each trial.")
    controller: ControllerSpec | None = Field(None, description="Overrides for this block.")
    safety: SafetySpec | None = Field(None, description="Overrides for this block.")
    sensor_model: SensorModelSpec | None = Field(None, description="Overrides for this block.")
    repeat: RepeatPolicy | None = Field(None, description="Repeat policy for this block.")


class TrialBlock(BlockBase):
    """Trials that pull the sleeve along the arm: practice, recorded trials or demos."""

    kind: Literal["practice", "trial", "demo"] = Field(
        description="practice: not analysed; trial: the study's recorded trials; "
        "demo: demonstrations (recorded, analysed separately)."
    )
    methods: list[str] | None = Field(
        None,
        min_length=1,
        description="Method names (keys of `methods`); format /2 may set `method` as a "
        "factor or conditions column instead.",
    )
    start_heights_cm: list[PositiveCm] | None = Field(
        None,
        min_length=1,
        description="Start heights of the plate in cm, measured up from the top of the "
        "participant's fist; format /2 may set `start_height_cm` as a factor or conditions "
        "column instead (there 0 is level with the fist and negative is below it).",
    )
    repetitions: int = Field(1, ge=1, le=100, description="Repetitions of each height × method.")
    garment: str | None = Field(
        None, description="Garment name (a key of `garments`); /2 may make it a factor."
    )
    clothing: str | None = Field(None, description="Clothing worn under it (key of `clothing`).")
    motion: MotionSpec = Field(
        default_factory=MotionSpec, description="How the participant moves the arm."
    )
    condition: Slug = Field("static", description="Condition label used by the analysis.")
    order: Order = Field(
        default_factory=FixedOrder,
        description="Order of the block's trials (mode: fixed, alternate, randomized, "
        "counterbalanced).",
    )
    recorded: StrictBool | None = Field(
        None, description="Counts toward the study's analysis (default: all but practice)."
    )
    # --- format /2 ---
    task: Literal["dressing", "wiping"] = Field(
        "dressing",
        description="/2: dressing pulls a garment along the limb; wiping moves a washcloth "
        "over it (bathing).",
    )
    factors: dict[str, Annotated[list[LevelValue], Field(min_length=1, max_length=100)]] = Field(
        default_factory=dict,
        description="/2: factors crossed in this block, name -> levels; a name is a trial "
        "parameter or a declared variable.",
    )
    conditions: list[dict[str, LevelValue]] = Field(
        default_factory=list,
        max_length=1000,
        description="/2: conditions rows (factor -> value), crossed with `factors`.",
    )
    conditions_file: str | None = Field(
        None,
        max_length=200,
        description="/2: a CSV or TSV conditions table next to the protocol (first row: "
        "factor names); its rows are read into `conditions`.",
    )
    after_trial: list[str] = Field(
        default_factory=list, description="/2: measures asked after each attempt."
    )
    after_block: list[str] = Field(
        default_factory=list, description="/2: measures asked when the block is over."
    )
    # --- format /2.1 ---
    outcome_question: OutcomeQuestion | None = Field(
        None,
        description="/2.1: this block's own outcome question and answers (default: the "
        "protocol's), e.g. a bathing block's words beside a dressing block's.",
    )

    @model_validator(mode="after")
    def _unique_levels(self) -> TrialBlock:
        lists: list[tuple[FieldPath, Sequence[object]]] = [
            (("methods",), self.methods or []),
            (("start_heights_cm",), self.start_heights_cm or []),
        ]
        lists += [(("factors", f), v) for f, v in self.factors.items()]
        _raise_if(
            [
                ((*at, i), f"{values[i]!r} is listed more than once")
                for at, values in lists
                for i in _repeated(values)
            ]
        )
        return self

    def factor_names(self) -> list[str]:
        """Every factor this block varies or sets, in order (method and height first)."""
        names = ["start_height_cm"] if self.start_heights_cm is not None else []
        names += ["method"] if self.methods is not None else []
        names += list(self.factors)
        names += [k for row in self.conditions[:1] for k in row if k not in names]
        return [n for n in names if n != REPETITIONS_COLUMN]

    @property
    def is_recorded(self) -> bool:
        return self.kind != "practice" if self.recorded is None else self.recorded

    def row_repetitions(self) -> bool:
        """Whether the conditions rows say how often each runs (a repetitions column)."""
        return any(REPETITIONS_COLUMN in row for row in self.conditions)


class CalibrationBlock(BlockBase):
    """Per-participant sweep: descend to contact, rise, descend again, at each location."""

    kind: Literal["calibration"] = Field(description="A calibration sweep block.")
    locations_cm: list[Annotated[float, Field(ge=0, le=200)]] = Field(
        min_length=1, description="Locations along the arm from the fist (cm)."
    )
    start_height_cm: PositiveCm = Field(15.0, description="Start above the arm (cm).")
    rise_cm: PositiveCm = Field(15.0, description="How far to rise after contact (cm).")
    speed_cm_s: SpeedCmS = Field(1.0, ge=0.01, le=10, description="Vertical speed (cm/s).")
    contact_delta_c_counts: float = Field(
        300.0, gt=0, description="ΔC above which the plate counts as touching (counts)."
    )
    recorded: StrictBool = Field(True, description="Counts toward the study's data.")


class InstructionsStep(Strict):
    """/2: text the operator reads out; the session waits for the operator."""

    kind: Literal["instructions"] = Field(description="Instructions to read out.")
    id: Slug = Field(description="Unique step identifier.")
    title: OptionalText = Field("", description="Shown above the text.")
    text: Paragraph = Field(min_length=1, description="What the operator reads.")


class BreakStep(Strict):
    """/2: a timed rest with a countdown; the operator may end it early (recorded)."""

    kind: Literal["break"] = Field(description="A timed break.")
    id: Slug = Field(description="Unique step identifier.")
    duration_s: DurationS = Field(ge=1, le=3600, description="Length of the break (s).")
    text: Paragraph = Field("", description="Shown during the break.")


class QuestionnaireStep(Strict):
    """/2: measures asked on their own, at this point of the session."""

    kind: Literal["questionnaire"] = Field(description="A questionnaire.")
    id: Slug = Field(description="Unique step identifier.")
    title: OptionalText = Field("", description="Shown above the questions.")
    measures: list[str] = Field(min_length=1, description="Names of measures (keys of `measures`).")


STEP_KINDS = frozenset({"instructions", "break", "questionnaire"})

Block = Annotated[
    TrialBlock | CalibrationBlock | InstructionsStep | BreakStep | QuestionnaireStep,
    Field(discriminator="kind"),
]
Step = InstructionsStep | BreakStep | QuestionnaireStep


class Variable(Strict):
    """/2: a factor that is not a trial parameter (e.g. the elbow's posture)."""

    description: Text = Field(description="What it is.")
    in_simulation: Literal["refuse", "ignore"] = Field(
        "refuse",
        description="What a dry run does: refuse (the simulator cannot model it) or ignore "
        "(every level simulated alike; the plan still records it).",
    )
    levels: list[LevelValue] | None = Field(
        None,
        min_length=1,
        max_length=100,
        description="/2.1: the values it may take; a factor level or conditions cell "
        "outside them is an error (default: any value).",
    )

    @model_validator(mode="after")
    def _unique_levels(self) -> Variable:
        levels = self.levels or []
        _raise_if([(("levels", i), f"{levels[i]!r} is listed more than once")
                   for i in _repeated(levels)])  # fmt: skip
        return self


class CapacitiveSensorSpec(Strict):
    """/2: the capacitive sensor the protocol is written for."""

    electrodes: int = Field(1, ge=1, le=64, description="Number of electrodes (1: single-axis).")
    description: Paragraph = Field("", description="What the sensor is.")


def _default_methods() -> dict[str, MethodSpec]:
    return {
        "open_loop": MethodSpec(law="fixed_height", description="straight line, z fixed"),
        "capacitive": MethodSpec(law="capacitive_pd", description="capacitive PD tracking"),
    }


class Protocol(Strict):
    format: Literal[
        "trialrunner.protocol/1", "trialrunner.protocol/2", "trialrunner.protocol/2.1"
    ] = Field(description="Format and version.")
    study: StudyInfo = Field(description="What the study is and under which approval.")
    sensor_model: SensorModelSpec = Field(
        default_factory=SensorModelSpec,
        description="Capacitance-to-distance model (a rig's calibration overrides it).",
    )
    controller: ControllerSpec = Field(
        default_factory=ControllerSpec, description="Controller defaults for every block."
    )
    safety: SafetySpec = Field(
        default_factory=SafetySpec, description="Safety defaults for every block."
    )
    methods: dict[Slug, MethodSpec] = Field(
        default_factory=_default_methods,
        description="Methods by name (default: open_loop = fixed_height, "
        "capacitive = capacitive_pd).",
    )
    garments: dict[Slug, GarmentSpec] = Field(
        min_length=1, description="Garments by name (at least one)."
    )
    clothing: dict[Slug, ClothingSpec] = Field(
        default_factory=dict, description="Clothing worn under a garment, by name."
    )
    outcome_question: OutcomeQuestion = Field(
        default_factory=_default_question,
        description="Asked after each trial (default: the paper's question, answers "
        "success / caught / missed).",
    )
    repeat: RepeatPolicy = Field(
        default_factory=RepeatPolicy, description="Default repeat policy for every block."
    )
    blocks: list[Block] = Field(
        min_length=1,
        description="The session's blocks (and, in /2, steps), in the order listed.",
    )
    # --- format /2 ---
    variables: dict[Slug, Variable] = Field(
        default_factory=dict, description="/2: factors that are not trial parameters."
    )
    motions: dict[Slug, MotionSpec] = Field(
        default_factory=dict, description="/2: named limb motions for the `motion` factor."
    )
    measures: dict[Slug, Measure] = Field(
        default_factory=dict, description="/2: participant measures by name."
    )
    after_session: list[str] = Field(
        default_factory=list, description="/2: measures asked at the end of each session."
    )
    design: Design = Field(
        default_factory=Design, description="/2: block order, groups and sessions."
    )
    stopping_rules: list[StoppingRule] = Field(
        default_factory=list, description="/2: when to end a block or the session early."
    )
    capacitive_sensor: CapacitiveSensorSpec = Field(
        default_factory=CapacitiveSensorSpec, description="/2: the sensor written for."
    )

    @model_validator(mode="after")
    def _references(self) -> Protocol:
        items: list[tuple[FieldPath, str]] = []
        ids = [b.id for b in self.blocks]
        items += [
            (("blocks", i, "id"), f"duplicate block id {ids[i]!r}: blocks[{ids.index(ids[i])}] "
             "already has it")
            for i in _repeated(ids)
        ]  # fmt: skip
        top = {a.outcome for a in self.outcome_question.answers} | RESERVED_OUTCOMES
        policies: list[tuple[FieldPath, RepeatPolicy, set[str]]] = [(("repeat",), self.repeat, top)]
        policies += [
            (("blocks", i, "repeat"), b.repeat, set(self.question(b).outcome_words()))
            for i, b in enumerate(self.blocks)
            if not isinstance(b, Step) and b.repeat
        ]
        for where, policy, outcomes in policies:
            items += [
                (
                    (*where, "when", j),
                    f"unknown outcome {o!r}; known: {', '.join(sorted(outcomes))}",
                )
                for j, o in enumerate(policy.when)
                if o not in outcomes
            ]
        items += [(("sensor_model", *p), m) for p, m in self.sensor_model.pole_problems()]
        if self.format == FORMAT:
            items += _v2_fields_in_v1(self) + _v21_fields_in_v2(self)
        else:
            items += _v2_problems(self)
            items += _v21_fields_in_v2(self) if self.format == FORMAT_2 else _v21_problems(self)
        for i, b in enumerate(self.blocks):
            if isinstance(b, Step):
                continue
            if b.sensor_model is not None:
                merged = merge(self.sensor_model, b.sensor_model)
                items += [
                    (("blocks", i, "sensor_model", *p), f"{m} (with the study's sensor_model)")
                    for p, m in merged.pole_problems()
                ]
            if isinstance(b, TrialBlock):
                items += [(("blocks", i, *p), m) for p, m in _trial_block_problems(self, b)]
            else:
                items += [(("blocks", i, *p), m) for p, m in _calibration_problems(self, b)]
        _raise_if(items)
        return self

    @property
    def level(self) -> tuple[int, ...]:
        """The format's version as numbers: (1,), (2,) or (2, 1)."""
        return tuple(int(x) for x in self.format.rsplit("/", 1)[1].split("."))

    def question(self, block: object) -> OutcomeQuestion:
        """The outcome question asked after ``block``'s trials (its own, or the protocol's)."""
        own = getattr(block, "outcome_question", None)
        return own if isinstance(own, OutcomeQuestion) else self.outcome_question

    def questions(self) -> list[tuple[str, OutcomeQuestion, list[str]]]:
        """Each outcome vocabulary in use: (its name, the question, the trial blocks
        asking it). The protocol's own is named ``outcome_question``; a block's own,
        after the block."""
        out: list[tuple[str, OutcomeQuestion, list[str]]] = []
        shared = [b.id for b in self.blocks if isinstance(b, TrialBlock)
                  and b.outcome_question is None]  # fmt: skip
        if shared or not any(isinstance(b, TrialBlock) for b in self.blocks):
            out.append(("outcome_question", self.outcome_question, shared))
        out += [(b.id, b.outcome_question, [b.id]) for b in self.blocks
                if isinstance(b, TrialBlock) and b.outcome_question is not None]  # fmt: skip
        return out

    def success_outcomes(self) -> frozenset[str]:
        """Every outcome that counts as a success in some block (check keeps the words
        consistent: an outcome is a success in every question or in none)."""
        return frozenset(o for _, q, _ in self.questions() for o in q.success_outcomes())


def _defined(names: Iterable[str]) -> str:
    listed = ", ".join(sorted(names))
    return f"defined: {listed}" if listed else "none are defined"


def condition_rows(block: TrialBlock) -> list[dict[str, Level]]:
    """The block's factors crossed (first listed outermost), each with every conditions row."""
    names = list(block.factors)
    crossed = [dict(zip(names, combo, strict=True))
               for combo in itertools.product(*block.factors.values())]  # fmt: skip
    return [{**f, **c} for f in crossed for c in (block.conditions or [{}])]


def block_levels(b: TrialBlock, name: str) -> list[Level]:
    """Every value parameter ``name`` takes in the block (its list, factor or column)."""
    fixed: dict[str, list[Level] | None] = {
        "method": list(b.methods) if b.methods is not None else None,
        "start_height_cm": list(b.start_heights_cm) if b.start_heights_cm is not None else None,
        "garment": [b.garment] if b.garment is not None else None,
        "clothing": [b.clothing] if b.clothing is not None else None,
    }
    out: list[Level] = list(fixed.get(name) or [])
    out += b.factors.get(name, [])
    out += [row[name] for row in b.conditions if name in row]
    return list(dict.fromkeys(out))


def _trial_block_problems(p: Protocol, b: TrialBlock) -> list[tuple[FieldPath, str]]:
    methods = [str(m) for m in block_levels(b, "method")]
    items: list[tuple[FieldPath, str]] = [
        (("methods", j), f"unknown method {m!r}; {_defined(p.methods)}")
        for j, m in enumerate(b.methods or [])
        if m not in p.methods
    ]
    if b.garment is not None and b.garment not in p.garments:
        items.append((("garment",), f"unknown garment {b.garment!r}; {_defined(p.garments)}"))
    if b.clothing is not None and b.clothing not in p.clothing:
        items.append((("clothing",), f"unknown clothing {b.clothing!r}; {_defined(p.clothing)}"))
    order = b.order
    if isinstance(order, AlternateOrder) and order.even_leads is not None:
        methods = list(b.methods or [])  # alternation rotates the block's `methods` list
        if order.even_leads not in methods:
            items.append(
                (
                    ("order", "even_leads"),
                    f"{order.even_leads!r} is not one of the block's methods "
                    f"({', '.join(methods)})",
                )
            )
        elif len(methods) < 2:
            items.append((("order", "even_leads"), "alternating needs at least two methods"))
    # The PD law descends toward d_desired: from the highest start that is a drop the
    # workspace must allow, or the workspace stop would end every such trial.
    safety = merge(p.safety, b.safety)
    controller = merge(p.controller, b.controller)
    heights = [float(h) for h in block_levels(b, "start_height_cm") if not isinstance(h, str)]
    for m in methods:
        spec = p.methods.get(m)
        if spec is None or spec.law != "capacitive_pd" or not heights:
            continue
        drop = max(heights) - merge(controller, spec.controller).d_desired_cm
        if drop > -safety.workspace.z_min_cm:
            items.append(
                (
                    ("start_heights_cm",),
                    f"method {m!r} would descend {drop:g} cm from the highest start, below "
                    f"the workspace's z_min_cm ({safety.workspace.z_min_cm:g})",
                )
            )
    return items


def _calibration_problems(p: Protocol, b: CalibrationBlock) -> list[tuple[FieldPath, str]]:
    ws = merge(p.safety, b.safety).workspace
    items: list[tuple[FieldPath, str]] = []
    if b.start_height_cm >= -ws.z_min_cm:
        items.append(
            (
                ("start_height_cm",),
                f"the sweep descends to contact {b.start_height_cm:g} cm below its start, "
                f"beyond the workspace's z_min_cm ({ws.z_min_cm:g})",
            )
        )
    if b.rise_cm - b.start_height_cm > ws.z_max_cm:
        items.append(
            (
                ("rise_cm",),
                f"rising {b.rise_cm:g} cm from contact ends above the workspace's z_max_cm "
                f"({ws.z_max_cm:g})",
            )
        )
    return items


# Fields format /2 adds (each with a default): a /1 file may not write them, and
# the canonical content of a /1 protocol leaves them out, so its hash is unchanged.
V2_TOP_FIELDS = ("variables", "motions", "measures", "after_session", "design",
                 "stopping_rules", "capacitive_sensor")  # fmt: skip
V2_BLOCK_FIELDS = ("task", "factors", "conditions", "conditions_file", "after_trial",
                   "after_block")  # fmt: skip
V2_QUESTION_FIELDS = ("from_simulation",)
_UPGRADE_HINT = "a format /2 field: write 'format: trialrunner.protocol/2.1' (or run " \
    "'trialrunner protocol upgrade FILE')"  # fmt: skip


V21_BLOCK_FIELDS = ("outcome_question",)
V21_VARIABLE_FIELDS = ("levels",)
V21_DESIGN_FIELDS = ("session_order",)
V21_ORDER_FIELDS = ("units",)
V21_MEASURE_FIELDS = ("simulation",)
_V21_HINT = f"a format /2.1 field: write 'format: {FORMAT_21}' (or run " \
    "'trialrunner protocol upgrade FILE')"  # fmt: skip


def _v21_fields_in_v2(p: Protocol) -> list[tuple[FieldPath, str]]:
    """Format /2.1 fields written in a /2 file (a /1 file is refused its /2 ones first)."""
    items: list[tuple[FieldPath, str]] = []
    for i, b in enumerate(p.blocks):
        if isinstance(b, TrialBlock):
            items += [(("blocks", i, f), _V21_HINT) for f in V21_BLOCK_FIELDS
                      if f in b.model_fields_set]  # fmt: skip
    for name, var in p.variables.items():
        items += [(("variables", name, f), _V21_HINT) for f in V21_VARIABLE_FIELDS
                  if f in var.model_fields_set]  # fmt: skip
    items += [(("design", f), _V21_HINT) for f in V21_DESIGN_FIELDS
              if f in p.design.model_fields_set]  # fmt: skip
    items += [(("design", "block_order", f), _V21_HINT) for f in V21_ORDER_FIELDS
              if f in p.design.block_order.model_fields_set]  # fmt: skip
    for name, m in p.measures.items():
        items += [(("measures", name, f), _V21_HINT) for f in V21_MEASURE_FIELDS
                  if f in m.model_fields_set]  # fmt: skip
    return items


def _v21_problems(p: Protocol) -> list[tuple[FieldPath, str]]:
    """What only format /2.1 can get wrong: units, session order, several vocabularies."""
    items: list[tuple[FieldPath, str]] = []
    ids = [b.id for b in p.blocks]
    order = p.design.block_order
    sessions = [list(s.blocks) for s in p.design.sessions] or [ids]
    seen: dict[str, int] = {}
    for u, unit in enumerate(order.units):
        at: FieldPath = ("design", "block_order", "units", u)
        for j, x in enumerate(unit):
            if x not in ids:
                items.append(((*at, j), f"unknown block {x!r}; {_defined(ids)}"))
            elif x in seen:
                items.append(((*at, j), f"{x!r} is already in unit {seen[x] + 1}"))
            seen.setdefault(x, u)
        homes = [s for s, listed in enumerate(sessions) if set(unit) & set(listed)]
        for s in homes:
            listed = sessions[s]
            places = sorted(listed.index(x) for x in unit if x in listed)
            if len(places) != len(unit):
                items.append((at, "its blocks are in different sessions; a unit stays in one"))
            elif places != list(range(places[0], places[0] + len(unit))):
                items.append((at, "write its blocks next to each other (a unit moves as one "
                              "piece), or make them two units"))  # fmt: skip
    items += _response_model_problems(p)
    if p.design.session_order.mode != "listed" and len(p.design.sessions) < 2:
        items.append((("design", "session_order", "mode"),
                      "ordering sessions needs at least two design.sessions"))  # fmt: skip
    # An outcome word means one thing everywhere: the summary counts successes by word.
    meaning: dict[str, tuple[bool, str]] = {}
    for name, q, _ in p.questions():
        for a in q.answers:
            first = meaning.setdefault(a.outcome, (a.success, name))
            if first[0] != a.success:
                where: FieldPath = (
                    ("outcome_question",)
                    if name == "outcome_question"
                    else ("blocks", ids.index(name), "outcome_question")
                )
                items.append(((*where, "answers", q.answers.index(a), "success"),
                              f"outcome {a.outcome!r} is {'' if first[0] else 'not '}a success "
                              f"in {first[1]}; an outcome word means the same in every "
                              "question"))  # fmt: skip
    return items


def _response_model_problems(p: Protocol) -> list[tuple[FieldPath, str]]:
    """A response model names factors that exist: a misspelt one would add nothing."""
    items: list[tuple[FieldPath, str]] = []
    numeric = [n for n, par in PARAMETERS.items() if par.kind == "number"]
    for name, m in p.measures.items():
        model = getattr(m, "simulation", None)
        if model is None:
            continue
        at: FieldPath = ("measures", name, "simulation")
        for f in model.slopes:
            if f not in numeric and f not in p.variables:
                items.append(((*at, "slopes", f), f"{f!r} is not a numeric trial parameter "
                              f"({', '.join(numeric)}) or a declared variable"))  # fmt: skip
        for f, offsets in model.levels.items():
            if f in p.variables:
                levels = p.variables[f].levels
                known = None if levels is None else {str(v) for v in levels}
            elif f in PARAMETERS and PARAMETERS[f].kind != "number":
                known = set(PARAMETERS[f].choices) or None
            else:
                items.append(
                    (
                        (*at, "levels", f),
                        f"{f!r} is not a named factor (a declared "
                        "variable, method, garment, clothing, motion, limb or side)",
                    )
                )
                continue
            items += [((*at, "levels", f, k), f"{k!r} is not a level of {f!r}: "
                       f"{', '.join(sorted(known))}") for k in offsets
                      if known is not None and k not in known]  # fmt: skip
    return items


def _v2_fields_in_v1(p: Protocol) -> list[tuple[FieldPath, str]]:
    items: list[tuple[FieldPath, str]] = [
        ((f,), _UPGRADE_HINT) for f in V2_TOP_FIELDS if f in p.model_fields_set
    ]
    items += [
        (("outcome_question", f), _UPGRADE_HINT)
        for f in V2_QUESTION_FIELDS
        if f in p.outcome_question.model_fields_set
    ]
    for i, b in enumerate(p.blocks):
        if isinstance(b, Step):
            items.append((("blocks", i, "kind"), f"kind {b.kind!r} is {_UPGRADE_HINT}"))
        elif isinstance(b, TrialBlock):
            items += [(("blocks", i, f), _UPGRADE_HINT) for f in V2_BLOCK_FIELDS
                      if f in b.model_fields_set]  # fmt: skip
            for name in ("methods", "start_heights_cm", "garment"):
                if getattr(b, name) is None:
                    items.append((("blocks", i, name), "required field is missing"))
    return items


def _v2_problems(p: Protocol) -> list[tuple[FieldPath, str]]:
    """What a /2 protocol gets wrong beyond single fields: names, tables, references."""
    items: list[tuple[FieldPath, str]] = []
    measures = set(p.measures)

    def measure_refs(at: FieldPath, names: list[str]) -> None:
        items.extend(
            ((*at, j), f"unknown measure {m!r}; {_defined(measures)}")
            for j, m in enumerate(names)
            if m not in measures
        )

    measure_refs(("after_session",), p.after_session)
    ids = [b.id for b in p.blocks]
    trial_ids = [b.id for b in p.blocks if isinstance(b, TrialBlock)]
    for i, b in enumerate(p.blocks):
        if isinstance(b, QuestionnaireStep):
            measure_refs(("blocks", i, "measures"), b.measures)
        if isinstance(b, TrialBlock):
            measure_refs(("blocks", i, "after_trial"), b.after_trial)
            measure_refs(("blocks", i, "after_block"), b.after_block)
            items += [(("blocks", i, *at), m) for at, m in _factor_problems(p, b)]
    order = p.design.block_order
    items += _block_order_problems(p)
    items += [
        (("design", "block_order", "blocks", j), f"unknown block {x!r}; {_defined(ids)}")
        for j, x in enumerate(order.blocks)
        if x not in ids
    ]
    items += [
        (("design", "block_order", "blocks", j), f"{order.blocks[j]!r} is listed more than once")
        for j in _repeated(order.blocks)
    ]
    for s, sess in enumerate(p.design.sessions):
        items += [
            (("design", "sessions", s, "blocks", j), f"unknown block {x!r}; {_defined(ids)}")
            for j, x in enumerate(sess.blocks)
            if x not in ids
        ]
    for g, group in enumerate(p.design.groups):
        for name, value in group.sets.items():
            at: FieldPath = ("design", "groups", g, "sets", name)
            items += [(at, m) for m in _value_problems(p, name, value)]
    outcomes = {o for _, q, _ in p.questions() for o in q.outcome_words()}
    reasons = {str(r) for r in StopReason}
    for r, rule in enumerate(p.stopping_rules):
        here: FieldPath = ("stopping_rules", r)
        if rule.count.stop_reason is not None and rule.count.stop_reason not in reasons:
            items.append(((*here, "count", "stop_reason"),
                          f"unknown stop reason {rule.count.stop_reason!r}; "
                          f"known: {', '.join(sorted(reasons))}"))  # fmt: skip
        items += [
            ((*here, "count", "outcome", j), f"unknown outcome {o!r}; {_defined(outcomes)}")
            for j, o in enumerate(rule.count.outcome)
            if o not in outcomes
        ]
        items += [
            ((*here, "blocks", j), f"not a trial block: {x!r}; {_defined(trial_ids)}")
            for j, x in enumerate(rule.blocks)
            if x not in trial_ids
        ]
    ids_rules = [r.id for r in p.stopping_rules]
    items += [(("stopping_rules", j, "id"), f"duplicate rule id {ids_rules[j]!r}")
              for j in _repeated(ids_rules)]  # fmt: skip
    return items


def _block_order_problems(p: Protocol) -> list[tuple[FieldPath, str]]:
    """A block order that would permute nothing, or everything, is a mistake: say so."""
    order = p.design.block_order
    at: FieldPath = ("design", "block_order")
    named = order.units or order.blocks
    if order.mode == "listed":
        if named:
            field = "units" if order.units else "blocks"
            return [((*at, field), "mode listed keeps the written order; name blocks only "
                     "with mode latin_square or randomized")]  # fmt: skip
        return []
    if order.units and order.blocks:
        return [((*at, "units"), "write blocks (each moves alone) or units, not both")]
    if not named:
        return [((*at, "mode" if "blocks" not in order.model_fields_set else "blocks"),
                 f"mode {order.mode} needs the blocks it orders: list at least two in "
                 "blocks (or, in /2.1, groups of blocks in units); the others keep their "
                 "places")]  # fmt: skip
    if len(named) < 2:
        field = "units" if order.units else "blocks"
        return [((*at, field), f"mode {order.mode} over one {field[:-1]} orders nothing: "
                 "name at least two")]  # fmt: skip
    return []


def _value_problems(p: Protocol, name: str, value: object) -> list[str]:
    param = PARAMETERS.get(name)
    if isinstance(value, str) and value.startswith(PARTICIPANT_PREFIX):
        return _participant_value_problems(p, name, value)
    if param is None:
        var = p.variables.get(name)
        if var is None:
            return [_unknown_factor(p, name)]
        if var.levels is not None and value not in var.levels:
            levels = ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in var.levels)
            return [f"{value!r} is not a declared level of variable {name!r}: {levels}"]
        return []
    problem = param.check(value)
    if problem is not None:
        return [problem]
    if param.table:
        table = getattr(p, param.table)
        if value not in table:
            return [f"unknown {name} {value!r}; {_defined(table)}"]
    return []


def _participant_value_problems(p: Protocol, name: str, value: str) -> list[str]:
    """``participant.forearm_length_cm``: a number from the participant's registry entry."""
    field = value.removeprefix(PARTICIPANT_PREFIX)
    if p.level < (2, 1):
        return [f"participant values are format /2.1: write 'format: {FORMAT_21}'"]
    known = ", ".join(PARTICIPANT_PREFIX + f for f in PARTICIPANT_VALUES)
    if field not in PARTICIPANT_VALUES:
        return [f"the participant file has no number {field!r}; known: {known}"]
    param = PARAMETERS.get(name)
    if param is None or param.kind != "number":
        return [f"{name!r} is not a numeric trial parameter; {value} cannot set it"]
    want, have = unit_of(name), unit_of(field)
    if want != have:
        return [f"{value} is in {have or 'no unit'}, {name} in {want or 'no unit'}"]
    return []


def _unknown_factor(p: Protocol, name: str) -> str:
    return (
        f"unknown factor {name!r}: use a trial parameter ({', '.join(PARAMETERS)}) or "
        f"declare it under `variables`; {_defined(p.variables).replace('defined', 'declared')}"
    )


def _factor_problems(p: Protocol, b: TrialBlock) -> list[tuple[FieldPath, str]]:
    items: list[tuple[FieldPath, str]] = []
    if b.conditions_file is not None:
        why = safe_relative(b.conditions_file)
        if why is not None:
            items.append((("conditions_file",), why))
    columns = list(b.conditions[0]) if b.conditions else []
    for j, row in enumerate(b.conditions):
        if list(row) != columns:
            items.append((("conditions", j), f"has columns {', '.join(row)}; the first row has "
                          f"{', '.join(columns)}"))  # fmt: skip
        for name, value in row.items():
            if name == REPETITIONS_COLUMN:
                items += [(("conditions", j, name), m) for m in _repetitions_problems(p, b, value)]
                continue
            items += [(("conditions", j, name), m) for m in _value_problems(p, name, value)]
    for name, levels in b.factors.items():
        if name == REPETITIONS_COLUMN:
            items.append(
                (
                    ("factors", name),
                    "repetitions is not a factor: write the block's "
                    "repetitions, or (in /2.1) a repetitions column of the conditions",
                )
            )
            continue
        if name in columns:
            items.append((("factors", name), "also a column of the conditions: set it once"))
        for j, value in enumerate(levels):
            items += [(("factors", name, j), m) for m in _value_problems(p, name, value)]
    given = set(b.factors) | set(columns)
    if not items:
        items += _fist_in_the_way(b)
    rate = merge(p.controller, b.controller).rate_hz
    for speed in block_levels(b, "speed_cm_s"):
        if isinstance(speed, float | int) and speed / rate > 5:
            items.append(((), f"speed_cm_s {speed:g} needs {speed / rate:g} cm per control step "
                          f"at {rate:g} Hz; at most 5 cm (raise controller.rate_hz)"))  # fmt: skip
    for name, field, what in (
        ("method", "methods", "the method"),
        ("start_height_cm", "start_heights_cm", "the start height"),
        ("garment", "garment", "the garment"),
    ):
        if getattr(b, field) is not None and name in given:
            items.append(((field,), f"{what} is also a factor or conditions column: set it once"))
        elif getattr(b, field) is None and name not in given:
            where = (
                "start_heights_cm (in cm, measured up from the top of the fist)"
                if field == "start_heights_cm"
                else field
            )
            items.append(((), f"{what} is not set: write {where} or a {name!r} factor"))
    return items


def _repetitions_problems(p: Protocol, b: TrialBlock, value: object) -> list[str]:
    if p.level < (2, 1):
        return [f"per-row repetitions are format /2.1: write 'format: {FORMAT_21}'"]
    if "repetitions" in b.model_fields_set:
        return ["the block also sets repetitions: set it once (per row, or for the block)"]
    if not isinstance(value, int | float) or not float(value).is_integer() or not 1 <= value <= 100:
        return [f"how often the row runs: a whole number from 1 to 100, not {value!r}"]
    return []


# A start at or below the top of the fist must be this far to the side, or the pull
# along the limb runs the plate into the fist: half a fist's breadth (~5 cm) plus
# half the plate's (~5 cm).
FIST_CLEARANCE_CM = 10.0


def _fist_in_the_way(b: TrialBlock) -> list[tuple[FieldPath, str]]:
    heights: list[Level] = list(b.start_heights_cm or [])
    out: list[tuple[FieldPath, str]] = []
    for row in condition_rows(b):
        for h in [row["start_height_cm"]] if "start_height_cm" in row else heights:
            side = row.get("lateral_offset_cm", 0.0)
            if isinstance(h, str) or isinstance(side, str):
                continue
            if h <= 0 and abs(side) < FIST_CLEARANCE_CM:
                out.append(((), f"a start {h:g} cm from the top of the fist (level with or below "
                            f"it) {side:g} cm to the side runs the plate into the fist; start "
                            f"above it or at least {FIST_CLEARANCE_CM:g} cm to the side "
                            "(lateral_offset_cm)"))  # fmt: skip
                return out
    return out


S = TypeVar("S", bound=Strict)


def merge(base: S, override: S | None) -> S:
    """Apply the fields *written* in ``override`` on top of ``base``, recursively."""
    if override is None:
        return base
    update: dict[str, object] = {}
    for name in override.model_fields_set:
        value = getattr(override, name)
        current = getattr(base, name)
        if isinstance(value, Strict) and isinstance(current, Strict):
            value = merge(current, value)
        update[name] = value
    return base.model_copy(update=update)
