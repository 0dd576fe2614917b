# Leave-one-pair-out check of ps_joint_kinetic_pooled: the shared parameters and the spread between
# pairs are calibrated on the other four energies, and the 25 uJ pair is predicted as a new pair of the
# population (its viscosity effect drawn from N(0, tau^2) per posterior draw), with the band of a new
# measurement, in results/ps_joint_kinetic_pooled_without_e25/holdout.csv (docs/calibration.md,
# "Pairs that differ").
extends: ps_joint_kinetic_pooled.yaml
name: ps_joint_kinetic_pooled_without_e25
description: PS kinetic law pooled across pairs, calibrated without 25 uJ; that pair predicted as a new one
holdout: ps_e25
predict: []                         # the pairs never measured: predicted by the full pooled case
