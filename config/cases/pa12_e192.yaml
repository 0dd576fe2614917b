# PA12 pair, E_in = 192 uJ, 1 ms pulse, chamber 155 degC (Hejmady et al. 2022; paper Table 1).
# Laser case: stable delta_p update (docs/model.md section 6), heat on, absorption from our ray tracer.
name: pa12_e192
description: PA12 particle pair sintered by a 192 uJ, 1 ms laser pulse
material: pa12
scene:
  chamber_temperature_C: 155.0      # degC
  end_time_s: 5.0                   # s, last neck point
  initial_neck_note: first measured point, a/R = 0.13973 at t = 0 (docs/model.md section 5)
  laser:
    energy_J: 192.0e-6              # J
    pulse_duration_s: 1.0e-3        # s (the 1.4 ms temperature peak confirms 1 ms)
contact:
  law: mercurydpm_stable
  sinter_type: viscoelastic
integration:
  fidelity: auto                    # per sample: quasi-static where its lag criterion allows, else dynamic first (docs/engine.md)
  steps_per_collision: 50           # dt <= t_c/50 of the stiffest k1 in the box
  steps_per_pulse: 50               # dt <= t_L/50
  max_time_step_s: 1.0e-4
fixed:
  k2max_ratio: 5.0                  # k2 = 5 k1 (Table 4)
  kc_ratio: 2.0                     # kc = 2 k1 (Table 4)
  restitution: 0.15                 # e (Table 4)
  plasticity_depth: 1.2599210498948732  # phi_f = cbrt(2) (text; Table 4 prints cbrt(4))
  sinter_adhesion_ratio: 1.0e-3     # f_s = 1e-3 k1, pull f_s D (replaces delta_a = 1 mm: docs/model.md section 8)
  # separation_distance defaults to R/4 (Table 4; a length, not 1/m)
  initial_neck_ratio: 0.13973        # a/R at t = 0: the first measured point
# Note on C1: the MercuryDPM sinter rates are dimensionally inconsistent (f_n/f_s is a length), so C1
# is an effective parameter; best-fit searches (neck + temperature) ended at C1 = 30 (PA12) and
# 0.06-130 (PS E19-E25), far above Table 3's 0.1, so the upper bound is widened -- but only as far as
# the dynamic model stays converged in dt over the whole box (halving dt moves a/R < 1e-3 at the measured
# points; tested):
# beyond it samples coalesce fully (a/R -> 1.255) and ring after the plastic cap.
parameters:                         # Table 3 box, widened where the fits need it
  - {name: fluidity, unit: 1/(Pa s), lower: 1.0e-03, upper: 5.0e+01, scale: log}            # C1 (see note)
  - {name: surface_tension, unit: N/m, lower: 0.01, upper: 0.06, scale: linear}    # gamma
  - {name: stiffness, unit: N/m, lower: 1.0e-5, upper: 3.0e-3, scale: log}         # k1
  - {name: convection, unit: W/(m^2 K), lower: 100.0, upper: 1000.0, scale: linear}  # h (Table 5 k_conv)
  - {name: emissivity, unit: "-", lower: 0.1, upper: 1.0, scale: linear}           # epsilon
  - {name: laser_gain, unit: "-", lower: 0.5, upper: 10.0, scale: log}          # explicit heating factor
  - {name: pulse_start, unit: s, lower: 0.0, upper: 1.0e-3, scale: linear}       # pulse-start offset
experiments:
  - name: pa12_e192
    neck_ratio: ../../data/experimental/pa12_e192_neck.csv
    temperature: ../../data/experimental/pa12_e192_temperature.csv
    noise:                          # sigma estimated (inverse-gamma prior, docs/calibration.md)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.05, 0.1, 0.2, 0.5, 1.0]}  # a spline resampled on a 0.035 s grid: AR(1) over the grid [s], chosen by evidence
      temperature: {scale: 1.5}     # K; camera points: independent
absorption:
  source: raytrace                  # e_i(delta/2R) from sintercal's tracer (exact intersections)
