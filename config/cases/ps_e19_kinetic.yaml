# One PS experiment (E_in = 19 uJ, 0.8 s pulse, chamber 53 degC) with the kinetic law in its staged form:
# the paper's visco-elastic stage x^7 ~ t (Eq. 12 with C1 = 1/(8 eta)), eta(T) by WLF at the published
# T_g = 100 degC (material file), evaluated at a neck temperature that lags (tau = l^2/alpha) the
# particle temperature plus a laser-heated zone excess H (E_in/t_L) e_i. No contact spring, no
# inertia (docs/engine.md, "Kinetic pair model"; why this form: README, "Which model").
# Heat: the engine's lumped balance.
# - h is bounded below by conduction into still gas, Nu = h (2R) / k_gas = 2, i.e. h >= k_gas / R:
#   k_air(60 degC) = 0.0287 W/(m K), R = 60 um -> h >= 478 W/(m^2 K).
# - emissivity fixed at 0.9 (polymers in the thermal infrared): radiation is ~3 % of the loss, so
#   the data cannot identify it.
# - laser_gain: one reconciliation factor of E_in with the thermometry, the same box as the joint case;
#   report absorbed/irradiated (energy.csv, table5.csv). Its box ends at 20 (PA12's is ~7): above,
#   the bulk balance turns step-like to carry the neck (gain ~185, absorbed/irradiated ~190, and
#   the temperature 15 K off, for 3 nats of evidence).
# - surface tension fixed at the measured 35.6 mN/m (material): only gamma/eta enters the neck rate.
name: ps_e19_kinetic
description: PS particle pair sintered by a 19 uJ, 0.8 s laser pulse (kinetic law)
material: ps
scene:
  chamber_temperature_C: 53.0       # degC
  end_time_s: 2.5                   # s
  initial_neck_note: the first measured point (fixed.initial_neck_ratio)
  laser:
    energy_J: 19.0e-6              # J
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
  initial_neck_ratio: 0.147326       # a/R at t = 0: the first measured point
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
    noise:                          # sigma estimated (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # digitised points whose misfit has a shape: AR(1), its correlation time [s] averaged over the grid (0: independent), chosen by evidence (docs/calibration.md)
      temperature: {scale: 1.5, correlation: ar1, correlation_time_s: 0.1, correlation_breaks_s: [0.8]}  # K; a smooth reconstructed curve on a 0.018 s grid, jumping at the pulse end
absorption:
  source: raytrace
