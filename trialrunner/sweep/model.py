"""The sweep file (format ``trialrunner.sweep/1``) as pydantic models, and its loader.

A sweep names a protocol (and the simulated rig), the parameter axes, how points
are drawn from them (``design: grid``: every combination; ``design: random``:
``samples`` seeded draws; ``design: one_at_a_time``: a baseline with every axis at
its default, then each axis' levels alone — a sensitivity analysis), how many
simulated participants run at each point, the seed and what is kept (``record``).
Paths are relative to the sweep file.

An axis targets one protocol field by its dotted path (``controller.kp``,
``blocks.tilt.motion.amplitude_cm``: list items by index or by ``id``) or one
simulation constant (``sim: garment.hang_fraction``), and gives its levels as
``values``, as ``factors`` of the field's default (``[0.75, 1.25]``: ±25 %; a
pair of numbers scales both), or as a ``range`` (``steps`` evenly spaced levels in a
grid, uniform draws in a random design; ``scale: log`` spaces or draws them
logarithmically).
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, StrictBool, StrictFloat, StrictInt, StrictStr, model_validator

from trialrunner.inputs.bounds import Paragraph, Text
from trialrunner.inputs.files import load_file
from trialrunner.inputs.protocol.model import FieldErrors, Slug
from trialrunner.inputs.strict import Listed, Strict
from trialrunner.inputs.yamlio import YamlDocument

SWEEP_FORMAT = "trialrunner.sweep/1"
RECORD_MODES = ("none", "summary", "full")
MAX_POINTS = 100_000
DOTTED = r"^[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*$"

AxisValue = StrictBool | StrictInt | StrictFloat | StrictStr | list[StrictInt | StrictFloat]


class Axis(Strict):
    """One parameter varied by the sweep.

    Shorthand: ``- controller.kp: [0.15, 0.3]`` is ``- protocol: controller.kp`` with
    ``values: [0.15, 0.3]``, and ``- sim.garment.hang_fraction: [0.7, 0.8]`` a
    simulation-constant axis with those values."""

    @model_validator(mode="before")
    @classmethod
    def _shorthand(cls, data: Any) -> Any:
        if not isinstance(data, dict) or len(data) != 1:
            return data
        ((key, value),) = data.items()
        if not isinstance(key, str) or key in cls.model_fields:
            return data
        if not isinstance(value, list):
            raise ValueError(
                f"{key}: the shorthand is '- FIELD.PATH: [level, ...]' (a list of levels); "
                "otherwise write '- protocol: FIELD.PATH' with 'values: [...]', 'factors: "
                "[...]' or 'range: [low, high]'"
            )
        if key.startswith("sim."):
            return {"sim": key[4:], "values": value}
        return {"protocol": key, "values": value}

    protocol: Annotated[str, Field(pattern=DOTTED, max_length=200)] | None = Field(
        None,
        description="Dotted path of a protocol field, e.g. controller.kp or "
        "blocks.tilt.motion.amplitude_cm (list items by index or by id).",
    )
    sim: Annotated[str, Field(pattern=DOTTED, max_length=200)] | None = Field(
        None, description="Dotted name of a simulation constant, e.g. garment.hang_fraction."
    )
    name: Slug | None = Field(
        None, description="Column name in the table (default: the path, dots kept)."
    )
    values: list[AxisValue] | None = Field(
        None, min_length=1, max_length=10_000, description="The levels, in the field's unit."
    )
    factors: list[Annotated[float, Field(gt=0, le=1000)]] | None = Field(
        None, min_length=1, max_length=1000,
        description="Levels as multiples of the default value (0.75, 1.25: ±25 %).",
    )  # fmt: skip
    range: Annotated[tuple[StrictInt | StrictFloat, StrictInt | StrictFloat], Listed] | None = (
        Field(
            None,
            description="[low, high]: steps levels in a grid, uniform draws in a random design.",
        )
    )
    steps: int | None = Field(
        None, ge=2, le=10_000, description="Grid only: evenly spaced levels across range."
    )
    scale: Literal["linear", "log"] = Field(
        "linear", description="Spacing (grid) or draws (random) across range: linear or log."
    )

    @model_validator(mode="after")
    def _one_target_one_level_set(self) -> Axis:
        items: list[tuple[tuple[str | int, ...], str]] = []
        if (self.protocol is None) == (self.sim is None):
            items.append(((), "give exactly one of protocol: FIELD.PATH or sim: CONSTANT"))
        given = [x for x in (self.values, self.factors, self.range) if x is not None]
        if len(given) != 1:
            items.append(((), "give exactly one of values: [...], factors: [...] or "
                              "range: [low, high]"))  # fmt: skip
        if self.range is not None:
            low, high = self.range
            if not low < high:
                items.append((("range",), f"low ({low}) must be below high ({high})"))
            elif self.scale == "log" and low <= 0:
                items.append((("range",), "scale: log needs a positive low end"))
        if self.range is None and self.steps is not None:
            items.append((("steps",), "steps goes with range"))
        if self.range is None and self.scale != "linear":
            items.append((("scale",), "scale goes with range"))
        if items:
            raise FieldErrors(items)
        return self

    @property
    def target(self) -> str:
        return self.protocol if self.protocol is not None else f"sim.{self.sim}"

    @property
    def column(self) -> str:
        return self.name or self.target


class Power(Strict):
    """Power by simulation: each replicate × study size is one simulated study, analysed
    on its own with participant-clustered intervals; power is the share that detect."""

    outcome: Annotated[str, Field(pattern=r"^[a-z0-9][a-z0-9_.-]*$", max_length=130)] = Field(
        "success",
        description="The table column compared: success (as 0/1), peak_force_n, "
        "tracking_error_mean_cm, contact_count, duration_s, …, or a measure asked after "
        "trials (its id, or id.item for a measure of several items)",
    )
    between: Annotated[str, Field(max_length=200)] = Field(
        description="The column whose two levels are compared: an attempt column "
        "(method, condition, start_height_cm, kind) or an axis' column."
    )
    levels: Annotated[
        tuple[StrictInt | StrictFloat | StrictStr, StrictInt | StrictFloat | StrictStr], Listed
    ] = Field(description="The two levels: [reference, other]; the effect is other − reference.")
    where: dict[
        Annotated[str, Field(max_length=200)], StrictBool | StrictInt | StrictFloat | StrictStr
    ] = Field(
        default_factory=dict,
        description="Only rows with these column values (e.g. kind: trial, "
        "start_height_cm: 15); always the final attempts of recorded trials.",
    )
    participants: list[Annotated[int, Field(ge=2, le=10_000)]] = Field(
        min_length=1, max_length=100,
        description="Study sizes: each replicate's first n participants (each ≤ participants).",
    )  # fmt: skip
    test: Literal["gee", "bootstrap"] = Field(
        "gee",
        description="gee: a GEE (identity link, independence working correlation) with "
        "bias-reduced participant-clustered standard errors and a t interval on n−1 "
        "degrees of freedom (statsmodels, extra 'stats'); bootstrap: a percentile "
        "interval resampling participants.",
    )
    alpha: float = Field(0.05, gt=0, lt=0.5, description="Two-sided level of the interval.")
    resamples: int = Field(1000, ge=100, le=100_000, description="bootstrap: resamples.")


class Sweep(Strict):
    format: Literal["trialrunner.sweep/1"] = Field(description="Format and version.")
    id: Slug = Field(description="Identifier of the sweep (titles, the summary).")
    title: Text | None = Field(None, description="Human-readable title.")
    description: Paragraph = Field("", description="What the sweep asks.")
    protocol: str = Field(
        min_length=1, max_length=1000, description="Protocol file, relative to the sweep file."
    )
    rig: str | None = Field(
        None,
        min_length=1,
        max_length=1000,
        description="Simulated rig, relative to the sweep file (default: rigs/sim.yaml "
        "from the current directory, as for dry-run).",
    )
    participants: int = Field(
        ge=1, le=10_000, description="Simulated participants (SIM01…) at every point."
    )
    seed: int = Field(0, ge=0, le=2**63 - 1, description="Seed of the whole sweep.")
    replicates: int = Field(
        1, ge=1, le=10_000,
        description="Independent simulated studies at every point: replicate 1 draws its "
        "participants from seed, replicate r from a seed derived from (seed, r).",
    )  # fmt: skip
    power: Power | None = Field(
        None, description="Power by simulation over the replicates (needs replicates ≥ 2)."
    )
    design: Literal["grid", "random", "one_at_a_time"] = Field(
        "grid",
        description="grid: every combination of the axes' levels; random: samples draws; "
        "one_at_a_time: a baseline at the defaults, then each axis' levels alone.",
    )
    samples: int | None = Field(
        None, ge=1, le=MAX_POINTS, description="random only: how many points to draw."
    )
    record: Literal["none", "summary", "full"] = Field(
        "none",
        description="none: the table only; summary: also each attempt's full summary "
        "(contacts, tracking, durations) per point; full: also every session's recordings.",
    )
    axes: list[Axis] = Field(min_length=1, max_length=100, description="The parameters varied.")

    @model_validator(mode="after")
    def _design(self) -> Sweep:
        items: list[tuple[tuple[str | int, ...], str]] = []
        if self.design == "random" and self.samples is None:
            items.append((("design",), "random needs samples: N (how many points to draw)"))
        if self.design == "grid" and self.samples is not None:
            items.append((("samples",), "samples goes with design: random"))
        for i, axis in enumerate(self.axes):
            if self.design != "random" and axis.range is not None and axis.steps is None:
                items.append((("axes", i, "range"), f"in a {self.design} design, a range "
                              "needs steps: N"))  # fmt: skip
            if self.design == "random" and axis.steps is not None:
                items.append((("axes", i, "steps"), "steps goes with design: grid"))
            if self.design == "random" and axis.factors is not None:
                items.append((("axes", i, "factors"), "factors go with design: grid or "
                              "one_at_a_time (draw from a range instead)"))  # fmt: skip
        if self.power is not None:
            if self.replicates < 2:
                items.append((("replicates",), "power needs replicates: N (N ≥ 2 simulated "
                              "studies per point; 100 or more for a power estimate)"))  # fmt: skip
            for n in self.power.participants:
                if n > self.participants:
                    items.append((("power", "participants"), f"a study of {n} needs "
                                  f"participants ≥ {n} (is {self.participants})"))  # fmt: skip
        columns = [a.column for a in self.axes]
        items += [
            (("axes", i), f"axis {columns[i]!r} appears twice (give one a name:)")
            for i in range(len(columns))
            if columns[i] in columns[:i]
        ]
        if items:
            raise FieldErrors(items)
        return self


@dataclass(frozen=True, slots=True)
class LoadedSweep:
    sweep: Sweep
    text: str
    path: Path
    document: YamlDocument = field(default_factory=lambda: YamlDocument(None), repr=False)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    def relative(self, name: str) -> Path:
        """A path the sweep names, relative to the sweep file's folder."""
        p = Path(name)
        return p if p.is_absolute() else Path(os.path.normpath(self.path.parent / p))


def load_sweep(path: str | Path) -> LoadedSweep:
    path = Path(path)
    loaded = load_file(Sweep, path, "sweep")
    return LoadedSweep(loaded.model, loaded.text, path, loaded.document)


def json_schema() -> dict[str, object]:
    schema = Sweep.model_json_schema(mode="validation")
    schema.pop("title", None)
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": f"{SWEEP_FORMAT} (sweep file)",
        **schema,
    }
