# Two trials for the export tests: one whose 2 N force limit stops it (a stop detail, and
# the stop acknowledged between attempts: /safety in session-run1.mcap), then a
# capacitive one (a tracking error).
format: trialrunner.protocol/1

study:
  id: export-units
  title: Export test (two trials, the first force-stopped)
  version: 1.0.0
  approval: "not for participants: export tests only"
  consent_form_version: "1"

garments:
  gown:
    description: hospital gown, short wide sleeve
    sleeve_length_cm: 25
    opening_width_cm: 20

blocks:
  - id: stopped
    kind: trial
    methods: [open_loop]
    start_heights_cm: [5]
    garment: gown
    safety:
      force_limit_n: 2
  - id: trials
    kind: trial
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
