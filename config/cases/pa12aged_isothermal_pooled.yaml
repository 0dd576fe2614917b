# Three isothermal pairs of a PA12 powder after one ageing cycle (R = 23.3, 30.5, 33.7 um), sintered
# under the conditions of the virgin replicates (data/experimental/README.md): the aged powder is
# slower and plateaus lower. The same model as pa12_isothermal_pooled (MercuryDPM's sinter law with
# the implicit plastic-overlap update, a shared fluidity C1 scaled per pair by exp(u_i),
# centred u_i ~ N(0, tau^2) less their mean, the spread calibrated), so the two powders' C1, delta_c and tau compare directly.
name: pa12aged_isothermal_pooled
description: Three isothermal aged-PA12 pairs, one fluidity with a per-pair effect (partial pooling)
material: pa12
scene:
  density_kg_m3: 1020.0             # kg/m^3
  chamber_temperature_C: 180.0      # degC: the viscosity's reference temperature (isothermal)
  end_time_s: 20.0                  # s
  heat: false
  initial_neck_note: a/R(0) = sqrt(2e-5), the MercuryDPM drivers' initial overlap
  initial_state: rest              # delta_p(0) = 0, as the MercuryDPM driver
contact:
  law: mercurydpm_stable
  sinter_type: viscoelastic
  softening: false
integration:
  fidelity: auto                    # dynamic through the start at rest (the first ~8 ms), then quasi-static:
                                    # within 3e-4 in a/R of the dynamic run, 1.8-26x cheaper (docs/engine.md)
  steps_per_collision: 50
  max_time_step_s: 1.0
fixed:
  stiffness: 3.21e-4                # N/m, k1 = 10 R
  k2max_ratio: 10.0                 # k2max = 10 k1
  kc_ratio: 1.0                     # kc = k1
  plasticity_depth: 1.45            # phi_f
  restitution: 0.1                  # e
  compliance: 3.0303030303030305e-10  # 1/Pa, C0 = 1/(2E), E = 1.65 GPa
  surface_tension: 0.041            # N/m
  initial_neck_ratio: 0.004472135954999579  # sqrt(2e-5)
parameters:
  - {name: fluidity, unit: 1/(Pa s), lower: 1.0e-3, upper: 100.0, scale: log}
  - {name: separation_distance, unit: m, lower: 1.0e-9, upper: 1.0e-3, scale: log}
  # f_s/k1: the constant adhesive pull f_s D that drives the first, visco-elastic neck (docs/model.md
  # section 8); fixed at the MercuryDPM driver's 0.0016 the law lags every pair before 1 s
  - {name: sinter_adhesion_ratio, unit: "-", lower: 1.0e-4, upper: 0.5, scale: log}
filter:
  # the samples under which the simulation-based calibration of this form (centred effects, no trend)
  # covers every shared parameter and tau inside its binomial 99 % band at 50 % and 90 %; at the
  # workflow's 80 samples and posterior ESS 200, tau's 90 % intervals held 0.815, the shared rate's
  # 0.855 (benchmarks/pooled_coverage.py --settings light --centred, docs/verification.md)
  n_samples: 120
  posterior_ess: 300
population:
  parameter: fluidity
  scale: log                        # each pair: C1 exp(u_i), u_i in natural-log units
  spread: {upper: 1.5}              # tau uniform on (0, 1.5): up to a factor 4.5 between pairs (1 sd)
  centred: true                     # C1 the pairs' mean, effects summing to zero: no ridge to sample
experiments:
  - name: pa12aged_r23p3
    neck_ratio: ../../data/experimental/pa12aged_isothermal_r23.3um_neck.csv
    scene: {radius_m: 23.30e-6}
    noise:                          # digitised on a 1/6 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.2, 0.5, 1.0, 2.0, 5.0]}
  - name: pa12aged_r30p5
    neck_ratio: ../../data/experimental/pa12aged_isothermal_r30.5um_neck.csv
    scene: {radius_m: 30.50e-6}
    noise:                          # digitised on a 1/6 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.2, 0.5, 1.0, 2.0, 5.0]}
  - name: pa12aged_r33p7
    neck_ratio: ../../data/experimental/pa12aged_isothermal_r33.7um_neck.csv
    scene: {radius_m: 33.70e-6}
    noise:                          # digitised on a 1/6 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.2, 0.5, 1.0, 2.0, 5.0]}
absorption:
  source: constant
  particle1: 0.0
  particle2: 0.0
