# ps_joint_kinetic with the pairs allowed to differ (partial pooling): each of the five PS energies is
# a different pair, and a pair's neck rate is set by more than the energy (first necks 0.147 ... 0.247
# before the laser acts; rates that fall by different shares during the pulse). Each pair scales the
# shared glass viscosity eta_g by exp(u_i), u_i ~ N(0, tau^2), with the spread tau calibrated: a
# per-pair log-rate offset, around a trend with the laser energy (docs/calibration.md, "Pairs that
# differ"). The temperature curve is one reconstruction counted once (as in ps_joint_kinetic): it
# cannot tell one pair from another.
extends: ps_joint_kinetic.yaml
name: ps_joint_kinetic_pooled
description: PS pairs at 19-27 uJ, kinetic law, shared parameters with a per-pair viscosity effect (partial pooling)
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
