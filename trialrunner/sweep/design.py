"""From a sweep file to its points: each a validated protocol and sim overrides.

Levels of an axis: its ``values``, its ``factors`` × the field's default (the
protocol's value, or the simulation's), or ``steps`` evenly spaced (linear or log)
levels across its ``range``. ``design: grid`` takes every combination, the first
axis varying slowest; ``design: random`` draws ``samples`` points, each axis' level
from its own stream seeded by (sweep seed, point, axis), uniformly from ``values``
or across ``range`` (log-uniformly with ``scale: log``); ``design: one_at_a_time``
is point 1 with every axis at its default, then each axis' levels in turn with the
others at their defaults (a level equal to the default is the baseline, not run
twice).

Every point is checked before anything runs: the path must name a protocol field
(or a simulation constant), the protocol with the value must validate, and it must
fit the rig's hard maxima. A problem is reported at the axis' line in the sweep
file, naming the point and the value.
"""

from __future__ import annotations

import itertools
import json
import math
import random
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from trialrunner.errors import InputError, Problem
from trialrunner.inputs.loader import (
    LoadedProtocol,
    LoadedRig,
    check_against_rig,
    protocol_from_text,
)
from trialrunner.inputs.protocol.model import Protocol
from trialrunner.inputs.protocol.plan import plan_session
from trialrunner.inputs.protocol.validate import problems_from
from trialrunner.inputs.yamlio import YamlDocument
from trialrunner.sweep.fields import FieldPathError, get_field, index_path, set_field
from trialrunner.sweep.model import MAX_POINTS, Axis, LoadedSweep
from trialrunner.sweep.simconst import default_value, sim_names, sim_problem

MAX_REPORTED = 10
IDLE = (
    "changes no planned trial at any point: every block or method that runs sets its "
    "own, or nothing reads it; sweep the path that is used (e.g. methods.<name>.controller.kp)"
)  # problems shown when many points fail the same way


@dataclass(frozen=True, slots=True)
class Point:
    index: int  # 1-based, in design order
    values: tuple[tuple[str, Any], ...]  # (column, level) per axis
    protocol: LoadedProtocol  # with the point's protocol-field values applied
    sim: tuple[tuple[str, Any], ...]  # simulation-constant overrides (name, value)
    varied: tuple[str, ...]  # the columns this point varies (one_at_a_time: one or none)

    def label(self) -> str:
        return ", ".join(f"{k}={_show(v)}" for k, v in self.values)


def _show(v: Any) -> str:
    return json.dumps(v) if isinstance(v, list | str | bool) else f"{v:g}"


def _tidy(x: float) -> float:
    """12 significant digits: 0.30000000000000004 is 0.3 in the table."""
    return float(f"{x:.12g}")


def _scaled(default: Any, factor: float) -> Any:
    if isinstance(default, bool) or not isinstance(default, int | float | list | tuple):
        raise ValueError(f"factors need a number (or numbers) as the default, not {default!r}")
    if isinstance(default, list | tuple):
        return [_scaled(d, factor) for d in default]
    if isinstance(default, int):
        return round(default * factor)
    return _tidy(default * factor)


def levels(axis: Axis, default: Any = None) -> list[Any]:
    if axis.values is not None:
        return list(axis.values)
    if axis.factors is not None:
        return [_scaled(default, f) for f in axis.factors]
    assert axis.range is not None and axis.steps is not None
    low, high = (float(x) for x in axis.range)
    n = axis.steps
    if axis.scale == "log":
        a, b = math.log(low), math.log(high)
        return [_tidy(math.exp(a + (b - a) * i / (n - 1))) for i in range(n)]
    return [_tidy(low + (high - low) * i / (n - 1)) for i in range(n)]


def draw(axis: Axis, seed: int, point: int) -> Any:
    """One random level of ``axis`` for point ``point`` (deterministic)."""
    rng = random.Random(f"trialrunner.sweep:{seed}:{point}:{axis.column}")
    if axis.values is not None:
        return rng.choice(axis.values)
    assert axis.range is not None
    low, high = (float(x) for x in axis.range)
    if axis.scale == "log":
        return _tidy(math.exp(rng.uniform(math.log(low), math.log(high))))
    return _tidy(rng.uniform(low, high))


def _checked_levels(axis: Axis, default: Any) -> list[Any]:
    """What to try before running: every level, or both ends of a random range."""
    if axis.range is None or axis.steps is not None:
        return levels(axis, default)
    return [float(x) for x in axis.range]


def _json(v: Any) -> Any:
    return [_json(x) for x in v] if isinstance(v, list | tuple) else v


def combinations(loaded: LoadedSweep, defaults: list[Any]) -> list[tuple[Any, ...]]:
    s = loaded.sweep
    if s.design == "random":
        assert s.samples is not None
        return [tuple(draw(a, s.seed, i) for a in s.axes) for i in range(1, s.samples + 1)]
    grid = [levels(a, d) for a, d in zip(s.axes, defaults, strict=True)]
    if s.design == "one_at_a_time":
        base = tuple(_json(d) for d in defaults)
        out = [base]
        for i, axis_levels in enumerate(grid):
            out += [(*base[:i], v, *base[i + 1 :]) for v in axis_levels if v != base[i]]
        return out
    count = math.prod(len(g) for g in grid)
    if count > MAX_POINTS:
        line, col = loaded.document.locate(("axes",))
        raise InputError(
            [Problem(str(loaded.path), line, col, "axes",
                     f"the grid has {count} points; at most {MAX_POINTS}")]
        )  # fmt: skip
    return list(itertools.product(*grid))


class _Problems:
    def __init__(self, loaded: LoadedSweep) -> None:
        self.loaded = loaded
        self.items: dict[str, Problem] = {}

    def add(self, axis: int | None, message: str) -> None:
        at: tuple[str | int, ...] = ("axes",) if axis is None else ("axes", axis)
        line, col = self.loaded.document.locate(at)
        path = "axes" if axis is None else f"axes[{axis}]"
        problem = Problem(str(self.loaded.path), line, col, path, message)
        self.items.setdefault(str(problem), problem)

    def raise_if_any(self) -> None:
        if self.items:
            items = list(self.items.values())
            if len(items) > MAX_REPORTED:
                rest = len(items) - MAX_REPORTED
                items = [*items[:MAX_REPORTED], Problem(items[0].file, 0, 0, "",
                                                         f"… and {rest} more")]  # fmt: skip
            raise InputError(items)


def _axis_of(loaded: LoadedSweep, problem_path: str, base: Protocol) -> int | None:
    """The axis a validation problem is about: the one whose path it starts with (list
    items by index, as the problem names them), else the only protocol axis (None: not
    clear which)."""
    dotted = _dotted(problem_path)
    fields = [(i, index_path(base, a.protocol))
              for i, a in enumerate(loaded.sweep.axes) if a.protocol]  # fmt: skip
    for i, path in fields:
        if dotted == path or dotted.startswith(path + "."):
            return i
    return fields[0][0] if len(fields) == 1 else None


def _dotted(path: str) -> str:
    return path.replace("[", ".").replace("]", "")


def _about(
    loaded: LoadedSweep, base: Protocol, p: Problem, n: int, label: str, combo: tuple[Any, ...]
) -> tuple[int | None, str]:
    """(axis, message) of a protocol problem at point ``n``: a value refused on its own
    is named by its axis and value (once, however many points have it), anything else
    by the point."""
    axis = _axis_of(loaded, p.path, base)
    if axis is not None:
        a = loaded.sweep.axes[axis]
        if a.protocol is not None and index_path(base, a.protocol) == _dotted(p.path):
            return axis, f"{a.column}={_show(combo[axis])}: {p.message}"
    return axis, f"point {n} ({label}): {p.path}: {p.message}"


def _point_text(base: LoadedProtocol, data: dict[str, Any], label: str, sweep_id: str) -> str:
    """The point's protocol as text the strict reader reads back exactly (JSON is YAML
    1.2); recordings embed it, so a session of the sweep is as self-describing as any."""
    header = f"# sweep {sweep_id}: {base.path} with {label}\n"
    return header + json.dumps(data, indent=2, ensure_ascii=False) + "\n"


def _defaults(loaded: LoadedSweep, base: LoadedProtocol, problems: _Problems) -> list[Any]:
    """Each axis' default (None where it is not needed and not known)."""
    needed = loaded.sweep.design == "one_at_a_time"
    out: list[Any] = []
    for i, a in enumerate(loaded.sweep.axes):
        value = None
        try:
            if a.sim is not None:
                if a.sim not in sim_names():
                    problems.add(i, f"sim {a.sim}: {sim_problem(a.sim, 0)}")
                else:
                    value = _json(default_value(a.sim))
            elif needed or a.factors is not None:
                value = get_field(base.protocol, a.target)
        except FieldPathError as exc:
            problems.add(i, f"protocol field {a.protocol}: {exc}")
        out.append(value)
    return out


def _check_sim_levels(loaded: LoadedSweep, defaults: list[Any], problems: _Problems) -> None:
    for i, (a, d) in enumerate(zip(loaded.sweep.axes, defaults, strict=True)):
        if a.sim is None:
            continue
        try:
            checked = _checked_levels(a, d)
        except ValueError as exc:
            problems.add(i, f"sim {a.sim}: {exc}")
            continue
        for level in checked:
            if (why := sim_problem(a.sim, level)) is not None:
                problems.add(i, f"sim {a.sim} = {_show(level)}: {why}")


@dataclass
class _Builder:
    loaded: LoadedSweep
    base: LoadedProtocol
    rig: LoadedRig
    defaults: list[Any]
    problems: _Problems

    def point(self, n: int, combo: tuple[Any, ...]) -> Point | None:
        """Point ``n`` at levels ``combo``, or None (its problems are recorded)."""
        axes = self.loaded.sweep.axes
        values = tuple((a.column, v) for a, v in zip(axes, combo, strict=True))
        label = ", ".join(f"{k}={_show(v)}" for k, v in values)
        data = self.base.document.data
        try:
            for a, v in zip(axes, combo, strict=True):
                if a.protocol is not None:
                    data = set_field(data, self.base.protocol, a.protocol, v)
        except FieldPathError as exc:
            self.problems.add(axes.index(a), f"protocol field {a.protocol}: {exc}")
            return None
        try:
            Protocol.model_validate(data)
        except ValidationError as exc:
            for p in problems_from(exc, Protocol, YamlDocument(data), str(self.base.path)):
                self.problems.add(*_about(self.loaded, self.base.protocol, p, n, label, combo))
            return None
        text = _point_text(self.base, data, label, self.loaded.sweep.id)
        protocol = protocol_from_text(text, self.base.path)
        for p in check_against_rig(protocol, self.rig):
            self.problems.add(*_about(self.loaded, self.base.protocol, p, n, label, combo))
        sim = tuple((a.sim, v) for a, v in zip(axes, combo, strict=True) if a.sim is not None)
        alone = self.loaded.sweep.design == "one_at_a_time"
        varied = tuple(
            a.column for a, v, d in zip(axes, combo, self.defaults, strict=True)
            if not alone or v != _json(d)
        )  # fmt: skip
        return Point(n, values, protocol, sim, varied)


def build_points(loaded: LoadedSweep, base: LoadedProtocol, rig: LoadedRig) -> list[Point]:
    """Every point of the sweep, validated; InputError (at the sweep's lines) otherwise."""
    problems = _Problems(loaded)
    defaults = _defaults(loaded, base, problems)
    problems.raise_if_any()
    _check_sim_levels(loaded, defaults, problems)
    problems.raise_if_any()
    try:
        combos = combinations(loaded, defaults)
    except ValueError as exc:  # a factor of a default that is not a number
        problems.add(None, str(exc))
        combos = []
    builder = _Builder(loaded, base, rig, defaults, problems)
    points = [p for n, c in enumerate(combos, start=1) if (p := builder.point(n, c)) is not None]
    problems.raise_if_any()
    for i in _idle_axes(loaded, points):
        problems.add(i, f"{loaded.sweep.axes[i].protocol} {IDLE}")
    problems.raise_if_any()
    return points


def _effect(point: Point) -> str:
    """What a point's protocol changes in a session: the planned trials' parameters
    (participant 1's plan) and the garments and clothing the world is built with."""
    p = point.protocol.protocol
    plan = plan_session(p, "SIM01", 1, 0)
    doc = {
        "trials": [_used(t.spec()) for t in plan.trials],
        "garments": {k: v.model_dump(mode="json") for k, v in p.garments.items()},
        "clothing": {k: v.model_dump(mode="json") for k, v in p.clothing.items()},
        "question": p.outcome_question.model_dump(mode="json"),
    }
    return json.dumps(doc, sort_keys=True)


def _used(spec: dict[str, Any]) -> dict[str, Any]:
    """A trial's spec without the gains its law never reads: only the PD law uses kp
    and kd (``control.py``); open loop and calibration sweeps carry them unused."""
    if spec.get("law") == "capacitive_pd":
        return spec
    controller = {k: v for k, v in spec["controller"].items() if k not in ("kp", "kd")}
    return {**spec, "controller": controller}


def _idle_axes(loaded: LoadedSweep, points: list[Point]) -> list[int]:
    """Protocol axes whose level never changes what runs, where that can be seen: some
    points differ only in that axis, and none of them run differently."""
    effects = {p.index: _effect(p) for p in points}
    idle = []
    for i, axis in enumerate(loaded.sweep.axes):
        if axis.protocol is None:
            continue
        groups: dict[str, list[int]] = {}
        for p in points:
            others = json.dumps([v for j, (_, v) in enumerate(p.values) if j != i])
            groups.setdefault(others, []).append(p.index)
        varied = [g for g in groups.values() if len(g) >= 2]
        if varied and all(len({effects[k] for k in g}) == 1 for g in varied):
            idle.append(i)
    return idle
