# Four isothermal virgin PA12 pairs of nearly equal size (R = 25.8, 28.9, 30.4, 32.1 um) sintered under
# the same conditions: replicates (data/experimental/README.md). Their necks differ by more than the
# radius effect, so one fluidity cannot fit them all: each pair is a draw from a population. The
# sinter law (MercuryDPM's, implicit plastic-overlap update) takes the radius of each pair; the
# fluidity C1 is the pairs' (geometric) mean and each pair scales it by exp(u_i), the u_i those of a
# population N(0, tau^2) less their mean (centred), with the spread tau calibrated (population;
# docs/calibration.md "Pairs that differ", "Centred effects"). The adhesive pull f_s/k1 is
# calibrated too (shared): least squares with it fixed at the driver's 0.0016 missed every pair's
# first second (0.035-0.067 per pair), with it free 0.019-0.040 (docs/verification.md).
# Isothermal: no heat, no laser; C1 is the fluidity at the (unrecorded) hot-stage temperature
# (the chamber temperature below sets nothing but that reference).
name: pa12_isothermal_pooled
description: Four isothermal virgin PA12 replicate pairs, one viscosity with a per-pair effect (partial pooling)
material: pa12
scene:
  density_kg_m3: 1020.0             # kg/m^3
  chamber_temperature_C: 180.0      # degC: the viscosity's reference temperature (isothermal)
  end_time_s: 15.0                  # s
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
  - name: pa12_r25p8
    neck_ratio: ../../data/experimental/pa12_isothermal_r25.8um_neck.csv
    scene: {radius_m: 25.84e-6}
    noise:                          # digitised on a 0.517 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.5, 1.0, 2.0, 5.0]}
  - name: pa12_r28p9
    neck_ratio: ../../data/experimental/pa12_isothermal_r28.9um_neck.csv
    scene: {radius_m: 28.85e-6}
    noise:                          # digitised on a 0.517 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.5, 1.0, 2.0, 5.0]}
  - name: pa12_r30p4
    neck_ratio: ../../data/experimental/pa12_isothermal_r30.4um_neck.csv
    scene: {radius_m: 30.44e-6}
    noise:                          # digitised on a 0.517 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.5, 1.0, 2.0, 5.0]}
  - name: pa12_r32p1
    neck_ratio: ../../data/experimental/pa12_isothermal_r32.1um_neck.csv
    scene: {radius_m: 32.10e-6}
    noise:                          # digitised on a 0.517 s grid; AR(1) over the grid [s] (0: independent)
      neck_ratio: {scale: 0.01, correlation: ar1, correlation_time_s: [0.0, 0.5, 1.0, 2.0, 5.0]}
absorption:
  source: constant
  particle1: 0.0
  particle2: 0.0
predict:                            # a pair never measured: a new member of the population
  - name: pa12_r40p0
    description: a 40 um virgin PA12 pair under the same conditions
    scene: {radius_m: 40.0e-6}
