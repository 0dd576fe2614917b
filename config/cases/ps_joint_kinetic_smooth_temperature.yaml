# ps_joint_kinetic with one change: the temperature residuals are scored with a smooth (Matern-3/2)
# correlation over a grid of lengths instead of an AR(1) at 0.1 s. The lumped heat model rises to a
# plateau where the reconstructed temperature ramps: a smooth misfit of ~3 K, which an AR(1) reads
# by its small steps as noise of ~1 K, so the band of a new temperature measurement came out a third
# as wide as the miss (docs/calibration.md, "correlation: matern32"; docs/verification.md, "The PS
# temperature's noise model"). Measured: the temperature then no longer sets the heating (laser gain
# 1.37 instead of 18, absorbed 1.3 times the irradiated instead of 17) and misses by 7-10 K; its band
# stays narrow (over one curve about a length long the misfit's size is not identifiable). Not in a
# shipped run: compare with
#   snakemake --cores 2 --configfile config/comparison.yaml --config \
#     'cases=[ps_joint_kinetic_pooled, ps_joint_kinetic_pooled_smooth_temperature]'
# Everything else (scene, parameters, neck noise, the temperature counted once) as ps_joint_kinetic.
name: ps_joint_kinetic_smooth_temperature
description: ps_joint_kinetic with a smooth (Matern-3/2) correlation of the temperature residuals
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
      temperature: {scale: 1.5, correlation: matern32, correlation_time_s: [0.05, 0.1, 0.2, 0.5, 1.0], correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 19.0e-6}
    fixed: {initial_neck_ratio: 0.147326}
  - name: ps_e21
    neck_ratio: ../../data/experimental/ps_e21_neck.csv
    temperature: ../../data/experimental/ps_e21_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: matern32, correlation_time_s: [0.05, 0.1, 0.2, 0.5, 1.0], correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 21.0e-6}
    fixed: {initial_neck_ratio: 0.160722}
  - name: ps_e23
    neck_ratio: ../../data/experimental/ps_e23_neck.csv
    temperature: ../../data/experimental/ps_e23_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: matern32, correlation_time_s: [0.05, 0.1, 0.2, 0.5, 1.0], correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 23.0e-6}
    fixed: {initial_neck_ratio: 0.146375}
  - name: ps_e25
    neck_ratio: ../../data/experimental/ps_e25_neck.csv
    temperature: ../../data/experimental/ps_e25_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: matern32, correlation_time_s: [0.05, 0.1, 0.2, 0.5, 1.0], correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 25.0e-6}
    fixed: {initial_neck_ratio: 0.246787}
  - name: ps_e27
    neck_ratio: ../../data/experimental/ps_e27_neck.csv
    temperature: ../../data/experimental/ps_e27_temperature.csv
    noise:                          # sigma estimated, one per group (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, group: ps_neck, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # one figure, one sigma; AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5, correlation: matern32, correlation_time_s: [0.05, 0.1, 0.2, 0.5, 1.0], correlation_breaks_s: [0.8], group: ps_temperature, one_curve: true}  # K; smooth reconstructed curves on a 0.018 s grid, jumping at the pulse end; the five files are one curve scaled by E_in: counted once
    scene: {laser_energy_J: 27.0e-6}
    fixed: {initial_neck_ratio: 0.23578}
absorption:
  source: raytrace
