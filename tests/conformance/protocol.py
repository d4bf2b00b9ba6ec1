"""The one format /2 protocol every mode is held to, and fast rigs to run it on.

Four planned trials in two blocks: an instruction first; a rating after every
trial; a stopping rule that ends block ``first`` after its second attempt (every
attempt counts, so it fires at trial 2 whatever the outcomes, skipping trial 3);
a questionnaire after that block; a break; one trial in block ``second``. The
trials are short (2 cm per control step at 10 Hz, 0.5 s settling), so a real-time
mode runs one in a few seconds.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
STUDY = "conformance"
PLANNED = 4
FIRES_AFTER = 2  # the stopping rule fires after trial 2 of block "first"
SKIPPED = [3]
RUN = [1, 2, 4]  # the trials that run

PROTOCOL = """\
format: trialrunner.protocol/2
study:
  id: conformance
  title: Every mode, one protocol (conformance tests)
  version: 1.0.0
  approval: "not for participants: tests only"
  consent_form_version: "1"
sensor_model:
  alpha_cm: 84.38
  beta_counts: 4.681
  delta_c_floor_counts: -3.5
  contact_distance_cm: 0.5
  range_cm: 10
  baseline_samples: 20
controller: {rate_hz: 10, step_along_arm_cm: 2, kp: 0.3, kd: 0.2, d_desired_cm: 5,
             settling_s: 0.5}
safety: {stale_ft_s: 0.5, stale_capacitance_s: 0.5}  # what a loaded 2-core CI machine meets
garments:
  gown: {sleeve_length_cm: 25, opening_width_cm: 20}
measures:
  comfort:
    type: likert
    prompt: How comfortable was it?
    points: 5
    anchors: [{point: 1, label: not at all}, {point: 5, label: very}]
  effort:
    type: number
    prompt: How much effort was it?
    min: 0
    max: 10
    integer: true
stopping_rules:
  - id: two-done
    scope: block
    blocks: [first]
    count: {outcome: [success, caught, missed, aborted, fault]}
    threshold: 2
blocks:
  - id: hello
    kind: instructions
    title: Welcome
    text: The robot will pull a sleeve onto the right arm.
  - id: first
    kind: trial
    methods: [capacitive]
    start_heights_cm: [5]
    repetitions: 3
    garment: gown
    after_trial: [comfort]
    after_block: [effort]
  - id: rest
    kind: break
    duration_s: 1
    text: A short rest.
  - id: second
    kind: trial
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    after_trial: [comfort]
"""


def write_protocol(folder: Path) -> Path:
    path = folder / "conformance.yaml"
    path.write_text(PROTOCOL)
    return path


def fast_rig(text: str, path: Path) -> Path:
    """``text`` (a rig file) allowing the protocol's 20 cm/s, written to ``path``."""
    path.write_text(text.replace("max_speed_cm_s: 10\n", "max_speed_cm_s: 25\n"))
    return path
