# Joint calibration of the five PS experiments (E_in = 19 ... 27 uJ, 0.8 s pulse, chamber 53 degC):
# shared surface tension, stiffness, convection, emissivity and laser gain; one fluidity C1 per energy
# (the paper's Fig. 16 shows C1 rising with energy). Each experiment keeps its own laser energy and
# starts from its own first measured neck. Log-likelihoods of the experiments add; the five temperature
# files are one reconstructed curve scaled by E_in (data/experimental/README.md), so the temperature
# enters once, through the first calibrated experiment (noise one_curve; docs/calibration.md).
name: ps_joint
description: PS particle pairs at 19, 21, 23, 25 and 27 uJ calibrated jointly
material: ps
scene:
  chamber_temperature_C: 53.0       # degC
  end_time_s: 2.5                   # s
  initial_neck_note: each experiment's first measured point (experiments[].fixed.initial_neck_ratio)
  laser:
    energy_J: 23.0e-6               # J; overridden per experiment below
    pulse_duration_s: 0.8           # s
contact:
  law: mercurydpm_stable
  sinter_type: viscoelastic
integration:
  fidelity: auto                    # per sample: quasi-static where its lag criterion allows, else dynamic first (docs/engine.md)
  steps_per_collision: 50
  steps_per_pulse: 50
  max_time_step_s: 1.0e-4
fixed:
  k2max_ratio: 5.0                  # k2 = 5 k1 (Table 4)
  kc_ratio: 2.0                     # kc = 2 k1 (Table 4)
  restitution: 0.15                 # e (Table 4)
  plasticity_depth: 1.2599210498948732  # phi_f = cbrt(2)
  sinter_adhesion_ratio: 1.0e-3     # f_s = 1e-3 k1 (docs/model.md section 8)
# C1 bounds as in the single-energy PS cases (converged over the box; see ps_e19.yaml)
parameters:
  - {name: fluidity_e19, model: fluidity, unit: 1/(Pa s), lower: 1.0e-03, upper: 2.0e+02, scale: log, experiments: [ps_e19]}
  - {name: fluidity_e21, model: fluidity, unit: 1/(Pa s), lower: 1.0e-03, upper: 2.0e+02, scale: log, experiments: [ps_e21]}
  - {name: fluidity_e23, model: fluidity, unit: 1/(Pa s), lower: 1.0e-03, upper: 2.0e+02, scale: log, experiments: [ps_e23]}
  - {name: fluidity_e25, model: fluidity, unit: 1/(Pa s), lower: 1.0e-03, upper: 2.0e+02, scale: log, experiments: [ps_e25]}
  - {name: fluidity_e27, model: fluidity, unit: 1/(Pa s), lower: 1.0e-03, upper: 2.0e+02, scale: log, experiments: [ps_e27]}
  - {name: surface_tension, unit: N/m, lower: 0.01, upper: 0.06, scale: linear}
  - {name: stiffness, unit: N/m, lower: 1.0e-5, upper: 3.0e-3, scale: log}
  - {name: convection, unit: W/(m^2 K), lower: 100.0, upper: 1000.0, scale: linear}
  - {name: emissivity, unit: "-", lower: 0.1, upper: 1.0, scale: linear}
  - {name: laser_gain, unit: "-", lower: 0.5, upper: 10.0, scale: log}
experiments:
  - name: ps_e19
    neck_ratio: ../../data/experimental/ps_e19_neck.csv
    temperature: ../../data/experimental/ps_e19_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: ar1, correlation_time_s: 0.1, correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 19.0e-6}
    fixed: {initial_neck_ratio: 0.147326}
  - name: ps_e21
    neck_ratio: ../../data/experimental/ps_e21_neck.csv
    temperature: ../../data/experimental/ps_e21_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: ar1, correlation_time_s: 0.1, correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 21.0e-6}
    fixed: {initial_neck_ratio: 0.160722}
  - name: ps_e23
    neck_ratio: ../../data/experimental/ps_e23_neck.csv
    temperature: ../../data/experimental/ps_e23_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: ar1, correlation_time_s: 0.1, correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 23.0e-6}
    fixed: {initial_neck_ratio: 0.146375}
  - name: ps_e25
    neck_ratio: ../../data/experimental/ps_e25_neck.csv
    temperature: ../../data/experimental/ps_e25_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: ar1, correlation_time_s: 0.1, correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 25.0e-6}
    fixed: {initial_neck_ratio: 0.246787}
  - name: ps_e27
    neck_ratio: ../../data/experimental/ps_e27_neck.csv
    temperature: ../../data/experimental/ps_e27_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: ar1, correlation_time_s: 0.1, correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 27.0e-6}
    fixed: {initial_neck_ratio: 0.23578}
absorption:
  source: raytrace
