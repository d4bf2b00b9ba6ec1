# yaml-language-server: $schema=../docs/campaign.schema.json
# Every simulated fault, drawn at random over the smoke protocol on the simulated rig
# (docs/safety.md, "Fault campaigns"): trialrunner campaign campaigns/smoke-faults.yaml --out DIR
format: trialrunner.campaign/1
protocol: ../protocols/smoke.yaml
rig: ../rigs/sim.yaml
sessions: 1000
seed: 0
participants: 20
at_s: [5, 200]
control_fraction: 0.02
