# Leave-one-out check of ps_joint_kinetic (an interpolation in energy): the shared material parameters are
# calibrated on the other four energies and the 21 uJ experiment is predicted from their posterior,
# with its 5-95 % band, in results/ps_joint_kinetic_without_e21/holdout.csv (docs/calibration.md,
# "Hold-out prediction").
extends: ps_joint_kinetic.yaml
name: ps_joint_kinetic_without_e21
description: PS kinetic law calibrated on 19, 23, 25, 27 uJ; 21 uJ predicted
holdout: ps_e21
