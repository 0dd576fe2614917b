# The five PS experiments (E_in = 19 ... 27 uJ, 0.8 s pulse, chamber 53 degC) with the kinetic law and
# one set of shared material parameters (no parameter per energy), in its staged form: the paper's
# visco-elastic stage x^7 ~ t (Eq. 12 with C1 = 1/(8 eta)), eta(T) by WLF at the published
# T_g = 100 degC (material file), evaluated at a neck temperature that lags (tau = l^2/alpha) the
# particle temperature plus a laser-heated zone excess H (E_in/t_L) e_i. No contact spring, no
# inertia (docs/engine.md, "Kinetic pair model"; why this form: README, "Which model"). Each
# experiment keeps its own laser energy and starts from its own first measured neck; the
# log-likelihoods of the experiments add. The five temperature files are one reconstructed curve
# scaled by E_in (data/experimental/README.md): the temperature enters once, through the first
# calibrated experiment (noise one_curve; docs/calibration.md), the others are predicted.
# Heat: the engine's lumped balance.
# - h is bounded below by conduction into still gas, Nu = h (2R) / k_gas = 2, i.e. h >= k_gas / R:
#   k_air(60 degC) = 0.0287 W/(m K), R = 60 um -> h >= 478 W/(m^2 K).
# - emissivity fixed at 0.9 (polymers in the thermal infrared): radiation is ~3 % of the loss, so
#   the data cannot identify it.
# - laser_gain: one reconciliation factor of E_in with the thermometry, shared by all PS energies;
#   report absorbed/irradiated (energy.csv, table5.csv). Its box ends at 20 (PA12's is ~7): above,
#   the bulk balance turns step-like to carry the neck (gain ~185, absorbed/irradiated ~190, and
#   the temperature 15 K off, for 3 nats of evidence).
# - surface tension fixed at the measured 35.6 mN/m (material): only gamma/eta enters the neck rate.
name: ps_joint_kinetic
description: PS particle pairs at 19, 21, 23, 25 and 27 uJ, one shared parameter set (kinetic law)
material: ps
scene:
  chamber_temperature_C: 53.0       # degC
  end_time_s: 2.5                   # s
  initial_neck_note: each experiment's first measured point (experiments[].fixed.initial_neck_ratio)
  laser:
    energy_J: 23.0e-6                # J
    pulse_duration_s: 0.8           # s
contact:
  law: kinetic
  neck_law: staged                  # x^7 ~ t up to a/R = 1.14 (delta_c = R/4), then Pokluda
integration:
  time_step_s: 1.0e-4               # s: output grid only (rows bracket each measured time)
  quasistatic: {rtol: 1.0e-5}       # relative tolerance of the adaptive step
fixed:
  emissivity: 0.9                   # - (see above)
  separation_distance: 15.0e-6      # m: delta_c = R/4 (Table 4); the rate holds delta_c^2/eta_g only
  viscosity_reference_temperature: 373.15  # K: T_g of PS, 100 degC (material; calibrating it leaves a ridge with eta_g)
# all parameters shared by the experiments (material constants and one laser gain)
parameters:
  - {name: viscosity, unit: Pa s, lower: 1.0e+6, upper: 1.0e+20, scale: log}            # eta_g at T_g, centre 1e13
  - {name: laser_gain, unit: "-", lower: 1.0, upper: 20.0, scale: log}                   # one reconciliation factor (see above)
  - {name: convection, unit: W/(m^2 K), lower: 478.0, upper: 2000.0, scale: linear}      # h >= Nu=2 floor
  - {name: neck_lag_length, unit: m, lower: 1.0e-6, upper: 1.2e-4, scale: log}           # l: tau = l^2/alpha, l <= 2R
  - {name: neck_heating, unit: K/W, lower: 1.0e+4, upper: 1.0e+10, scale: log}           # zone excess per absorbed beam watt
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
