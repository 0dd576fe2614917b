# PA12 pair, E_in = 192 uJ, 1 ms pulse, chamber 155 degC, with the kinetic law: quasi-static viscous
# sintering (Pokluda's corrected Eq. 21/24), eta(T) Arrhenius from the material file, evaluated at a
# neck temperature that lags the particle temperature (tau = l^2/alpha; l = 0: no lag). No contact
# spring, no inertia (docs/engine.md, "Kinetic pair model").
# Heat: the engine's lumped balance.
# - h is bounded below by conduction into still gas, Nu = h (2R) / k_gas = 2, i.e. h >= k_gas / R:
#   k_air(155 degC) = 0.0356 W/(m K), R = 125 um -> h >= 285 W/(m^2 K).
# - emissivity fixed at 0.9 (polymers in the thermal infrared): radiation is ~1.5 % of the loss, so
#   the data cannot identify it.
# - laser_gain: one reconciliation factor of E_in with the thermometry for PA12 (the lumped particle
#   needs several times the irradiated energy to show the measured rise); report absorbed/irradiated.
# - surface tension fixed at the measured 34.3 mN/m (material): only gamma/eta enters the neck rate.
name: pa12_e192_kinetic
description: PA12 particle pair sintered by a 192 uJ, 1 ms laser pulse (kinetic law)
material: pa12
scene:
  chamber_temperature_C: 155.0      # degC
  end_time_s: 5.0                   # s, last neck point
  initial_neck_note: first measured point, a/R = 0.13973 at t = 0 (model.md section 5)
  laser:
    energy_J: 192.0e-6              # J
    pulse_duration_s: 1.0e-3        # s
contact:
  law: kinetic
integration:
  time_step_s: 1.0e-5               # s: output grid only (rows bracket each measured time)
  quasistatic: {rtol: 1.0e-5}       # relative tolerance of the adaptive step
fixed:
  emissivity: 0.9                   # - (see above)
  initial_neck_ratio: 0.13973       # a/R at t = 0: the first measured point
parameters:
  - {name: viscosity, unit: Pa s, lower: 27.0, upper: 2700.0, scale: log}                 # eta at 180 degC, centre 270 (material)
  - {name: activation_energy, unit: J/mol, lower: 1.0e4, upper: 2.5e5, scale: log}       # E_a, centre 5e4 (material)
  - {name: laser_gain, unit: "-", lower: 1.0, upper: 30.0, scale: log}                   # explicit heating factor
  - {name: convection, unit: W/(m^2 K), lower: 285.0, upper: 1200.0, scale: linear}      # h >= Nu=2 floor
  - {name: pulse_start, unit: s, lower: 0.0, upper: 1.0e-3, scale: linear}               # pulse-start offset
  - {name: neck_lag_length, unit: m, lower: 1.0e-6, upper: 2.5e-4, scale: log}           # l: tau = l^2/alpha, l <= 2R
experiments:
  - name: pa12_e192
    neck_ratio: ../../data/experimental/pa12_e192_neck.csv
    temperature: ../../data/experimental/pa12_e192_temperature.csv
    noise:                          # sigma estimated (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # a spline resampled on a 0.035 s grid: AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5}     # K; camera points: independent
absorption:
  source: raytrace
