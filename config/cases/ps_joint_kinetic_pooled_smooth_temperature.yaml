# ps_joint_kinetic_pooled (its comments say why each setting) with the temperature residuals of
# ps_joint_kinetic_smooth_temperature: a smooth, Matern-3/2 correlation instead of an AR(1) at 0.1 s.
# Not in a shipped run (see that file for the command that compares the two).
extends: ps_joint_kinetic_smooth_temperature.yaml
name: ps_joint_kinetic_pooled_smooth_temperature
description: ps_joint_kinetic_pooled with a smooth (Matern-3/2) correlation of the temperature residuals
filter:                             # iteration 0 a draw of the population prior: bounded pooled weights
  first_design: prior               # (uniform: the pooled ESS kept collapsing, no posterior in 250 iterations)
  # the samples and components under which the simulation-based calibration of this form covers
  # inside its binomial band (80 samples and 2 components: tau and the slope at 0.82 for 0.90; with
  # posterior ESS 4000 the slope at 0.835, one replicate of 200 below it;
  # benchmarks/pooled_coverage.py --centred --trend, docs/verification.md)
  n_samples: 400
  max_num_components: 4
  # more iterations at beta = 1 than the SBC needed: at 600 the spread's upper tail is reached thinly
  # and log Z came out 0.3-0.4 nats low (two seeds; benchmarks/spread_tail.py shows why, docs/verification.md)
  posterior_ess: 4000
population:
  parameter: viscosity
  scale: log                        # each pair: eta_g exp(u_i), u_i in natural-log units
  spread: {upper: 3.0}              # tau uniform on (0, 3): up to a factor 20 in rate (1 sd)
  # the pairs' effects without a trend fell with the energy (+2.1 at 19 uJ ... -1.2 at 27 uJ): the
  # shared law misses part of the energy dependence, so the pairs are not exchangeable. A trend
  # slope x (E_i - E_ref)/E_ref (E_ref: the calibrated energies' mean) takes that part, and u_i
  # what remains between pairs.
  covariate: {name: laser_energy_J, slope_bound: 30.0}
  # eta_g and the slope the pairs' own least-squares line, the effects about it (summing to zero,
  # orthogonal to the energy): no ridge between the slope and a linear pattern in the effects
  centred: true
predict:                            # energies never measured: new pairs of the population, at the mean first neck of the five (0.187)
  - {name: ps_e20, scene: {laser_energy_J: 20.0e-6}, fixed: {initial_neck_ratio: 0.187}}
  - {name: ps_e22, scene: {laser_energy_J: 22.0e-6}, fixed: {initial_neck_ratio: 0.187}}
  - {name: ps_e24, scene: {laser_energy_J: 24.0e-6}, fixed: {initial_neck_ratio: 0.187}}
  - {name: ps_e26, scene: {laser_energy_J: 26.0e-6}, fixed: {initial_neck_ratio: 0.187}}
