# The paper's two gown arm-motion demos alone (without and with the long-sleeve shirt
# under the gown), for the power question of sweeps/shirt-power.yaml: the rest of the
# study (erickson2018-dressing.yaml) does not enter that analysis and would only cost time.
format: trialrunner.protocol/1
study:
  id: tilt-demos
  title: Arm-motion demos, gown, with and without a long-sleeve shirt
  version: 1.0.0
  approval: "simulation only"
  consent_form_version: "1"
  arm: right
sensor_model:
  alpha_cm: 84.38
  beta_counts: 4.681
  delta_c_floor_counts: -3.5
  contact_distance_cm: 0.5
  range_cm: 10
  baseline_samples: 50
controller: {rate_hz: 10, step_along_arm_cm: 0.5, kp: 0.3, kd: 0.2, d_desired_cm: 5, settling_s: 1.5}
safety:
  force_limit_n: 10
  stale_ft_s: 0.1
  stale_capacitance_s: 0.25
  max_z_step_cm: 2
  workspace: {x_min_cm: -5, x_max_cm: 95, y_abs_max_cm: 10, z_min_cm: -30, z_max_cm: 30}
garments:
  gown: {description: "hospital gown, short wide sleeve", sleeve_length_cm: 25, opening_width_cm: 20}
clothing:
  long_sleeve_shirt: {description: long-sleeve cotton shirt worn under the gown, thickness_cm: 0.2}
blocks:
  - id: tilt
    kind: demo
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    condition: tilt
    motion: {profile: random_tilt, amplitude_cm: 20, max_speed_cm_s: 5}
  - id: tilt-shirt
    kind: demo
    methods: [capacitive]
    start_heights_cm: [5]
    garment: gown
    clothing: long_sleeve_shirt
    condition: long-sleeve
    motion: {profile: random_tilt, amplitude_cm: 20, max_speed_cm_s: 5}
