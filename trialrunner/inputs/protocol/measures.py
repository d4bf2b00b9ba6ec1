"""Participant measures (format ``/2``): what is asked after a trial, a block or the session.

Four kinds, as PsychoPy's and jsPsych's survey components offer them: a rating
scale (Likert, with anchor labels on some points), a choice (one key per option), a
number (with bounds and a unit) and free text (bounded). ``nasa_tlx`` is the raw
NASA-TLX (Hart & Staveland 1988): six subscales rated 0–100 in steps of 5, and the
unweighted mean as the raw TLX score.

Every measure expands into items (one for a scale, six for the TLX); an answer is
one value per item, recorded with who answered (the participant through the
operator, or the simulated participant in a dry run).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from pydantic import Field, StrictBool, model_validator

from trialrunner.inputs.bounds import ShortText, Text, TextBound, check_text
from trialrunner.inputs.strict import Strict

SlugKey = Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_-]*$", max_length=64)]


class Anchor(Strict):
    point: int = Field(ge=1, le=11, description="The point of the scale labelled.")
    label: ShortText = Field(description="Its label.")


class ResponseModel(Strict):
    """/2.1: how the simulated participant answers a rating or number, so a dry run or a
    sweep can rehearse the analysis: mean + slope × each numeric factor's value +
    the offset of each named level + Gaussian noise, then rounded and clipped to the
    scale. Without one, simulated answers are uniform: they carry no signal."""

    mean: float = Field(ge=-1e6, le=1e6, description="The answer where every factor adds 0.")
    slopes: dict[SlugKey, Annotated[float, Field(ge=-1e6, le=1e6)]] = Field(
        default_factory=dict,
        description="Per numeric factor (or trial parameter set by one): added per unit of "
        "its value, e.g. {d_desired_cm: -0.5} (comfort falls 0.5 per cm).",
    )
    levels: dict[SlugKey, dict[str, Annotated[float, Field(ge=-1e6, le=1e6)]]] = Field(
        default_factory=dict,
        description="Per named factor: the offset of each level, e.g. {elbow: {bent: -1}}.",
    )
    noise_sd: float = Field(
        1.0, ge=0, le=1e6, description="Standard deviation of the noise added to each answer."
    )


class LikertMeasure(Strict):
    type: Literal["likert"] = Field(description="A rating scale of whole points.")
    prompt: Text = Field(description="What the operator reads out.")
    points: int = Field(ge=2, le=11, description="Number of points (1 … points).")
    anchors: list[Anchor] = Field(
        min_length=2,
        description="Labels of some points, at least both ends, e.g. "
        "[{point: 1, label: very uncomfortable}, {point: 7, label: very comfortable}].",
    )
    simulation: ResponseModel | None = Field(
        None, description="/2.1: how simulated participants answer (default: uniformly)."
    )

    @model_validator(mode="after")
    def _anchors_on_scale(self) -> LikertMeasure:
        points = [a.point for a in self.anchors]
        bad = [k for k in points if not 1 <= k <= self.points]
        if bad:
            raise ValueError(f"anchor {bad[0]} is not a point of the scale (1 … {self.points})")
        if len(set(points)) != len(points):
            raise ValueError("two anchors label the same point")
        if 1 not in points or self.points not in points:
            raise ValueError(f"label both ends of the scale: anchors 1 and {self.points}")
        return self


class ChoiceOption(Strict):
    key: str = Field(min_length=1, max_length=1, description="The key the operator presses.")
    value: SlugKey = Field(description="What is recorded.")
    label: ShortText = Field(description="What is read.")


class ChoiceMeasure(Strict):
    type: Literal["choice"] = Field(description="One of a few options.")
    prompt: Text = Field(description="What the operator reads out.")
    options: list[ChoiceOption] = Field(min_length=2, max_length=9, description="The options.")

    @model_validator(mode="after")
    def _unique(self) -> ChoiceMeasure:
        for attr in ("key", "value"):
            seen = [getattr(o, attr) for o in self.options]
            if len(set(seen)) != len(seen):
                raise ValueError(f"two options share a {attr}")
        return self


class NumberMeasure(Strict):
    type: Literal["number"] = Field(description="A number within bounds.")
    prompt: Text = Field(description="What the operator reads out.")
    min: float = Field(ge=-1e6, le=1e6, description="Smallest allowed answer.")
    max: float = Field(ge=-1e6, le=1e6, description="Largest allowed answer.")
    unit: Annotated[str, TextBound(0, 20)] = Field("", description="Unit shown and recorded.")
    integer: StrictBool = Field(False, description="Only whole numbers.")
    simulation: ResponseModel | None = Field(
        None, description="/2.1: how simulated participants answer (default: uniformly)."
    )

    @model_validator(mode="after")
    def _range(self) -> NumberMeasure:
        if self.max <= self.min:
            raise ValueError(f"max ({self.max:g}) must be greater than min ({self.min:g})")
        return self


class TextMeasure(Strict):
    type: Literal["text"] = Field(description="Free text (no personal data).")
    prompt: Text = Field(description="What the operator reads out.")
    max_length: int = Field(200, ge=1, le=2000, description="Longest answer (characters).")


class NasaTlxMeasure(Strict):
    type: Literal["nasa_tlx"] = Field(description="Raw NASA-TLX: six subscales, 0–100.")
    prompt: Text = Field(
        "Rate the task you just did on each scale.", description="Read before the subscales."
    )


Measure = Annotated[
    LikertMeasure | ChoiceMeasure | NumberMeasure | TextMeasure | NasaTlxMeasure,
    Field(discriminator="type"),
]

# (item, question, low anchor, high anchor): NASA Task Load Index, raw (unweighted).
NASA_TLX_SUBSCALES: tuple[tuple[str, str, str, str], ...] = (
    ("mental_demand", "How mentally demanding was the task?", "very low", "very high"),
    ("physical_demand", "How physically demanding was the task?", "very low", "very high"),
    (
        "temporal_demand",
        "How hurried or rushed was the pace of the task?",
        "very low",
        "very high",
    ),
    (
        "performance",
        "How successful were you in accomplishing what you were asked to do?",
        "perfect",
        "failure",
    ),
    (
        "effort",
        "How hard did you have to work to accomplish your level of performance?",
        "very low",
        "very high",
    ),
    (
        "frustration",
        "How insecure, discouraged, irritated, stressed and annoyed were you?",
        "very low",
        "very high",
    ),
)
TLX_STEP = 5


@dataclass(frozen=True, slots=True)
class Item:
    """One question the operator asks; answers are validated against it."""

    measure: str
    item: str  # == measure for single-item measures
    prompt: str
    kind: Literal["likert", "choice", "number", "text"]
    low: float = 0.0
    high: float = 0.0
    step: float = 1.0
    labels: tuple[tuple[str, str], ...] = ()  # (key or point, label)
    unit: str = ""
    max_length: int = 0
    simulation: ResponseModel | None = None  # /2.1: how a simulated participant answers

    def check(self, value: float | str) -> str | None:
        """What is wrong with an answer (None when it is valid)."""
        if self.kind == "text":
            if not isinstance(value, str) or len(value) > self.max_length:
                return f"text of at most {self.max_length} characters"
            try:
                check_text(value)
            except ValueError as exc:
                return f"plain text (it {exc})"
            return None
        if self.kind == "choice":
            allowed = [v for v, _ in self.labels]
            return None if value in allowed else f"one of {', '.join(allowed)}"
        if isinstance(value, str) or not self.low <= value <= self.high:
            return f"a number from {self.low:g} to {self.high:g}"
        if self.step and abs(value / self.step - round(value / self.step)) > 1e-9:
            return f"a multiple of {self.step:g}"
        return None


def items(name: str, m: LikertMeasure | ChoiceMeasure | NumberMeasure | TextMeasure | NasaTlxMeasure
          ) -> list[Item]:  # fmt: skip
    """The questions a measure asks, in order."""
    if isinstance(m, LikertMeasure):
        labels = tuple((str(a.point), a.label) for a in sorted(m.anchors, key=lambda a: a.point))
        return [Item(name, name, m.prompt, "likert", 1, m.points, 1, labels,
                     simulation=m.simulation)]  # fmt: skip
    if isinstance(m, ChoiceMeasure):
        opts = tuple((o.value, f"{o.key}: {o.label}") for o in m.options)
        return [Item(name, name, m.prompt, "choice", labels=opts)]
    if isinstance(m, NumberMeasure):
        step = 1.0 if m.integer else 0.0
        return [Item(name, name, m.prompt, "number", m.min, m.max, step, unit=m.unit,
                     simulation=m.simulation)]  # fmt: skip
    if isinstance(m, TextMeasure):
        return [Item(name, name, m.prompt, "text", max_length=m.max_length)]
    return [
        Item(name, sub, q, "likert", 0, 100, TLX_STEP, (("0", lo), ("100", hi)))
        for sub, q, lo, hi in NASA_TLX_SUBSCALES
    ]


def raw_tlx(values: dict[str, float]) -> float:
    """The raw TLX score: the unweighted mean of the six subscales."""
    return sum(values[s] for s, *_ in NASA_TLX_SUBSCALES) / len(NASA_TLX_SUBSCALES)
