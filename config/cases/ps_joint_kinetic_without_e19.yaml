# Leave-one-out check of ps_joint_kinetic (an extrapolation in energy): the shared material parameters are
# calibrated on the other four energies and the 19 uJ experiment is predicted from their posterior,
# with its 5-95 % band, in results/ps_joint_kinetic_without_e19/holdout.csv (docs/calibration.md,
# "Hold-out prediction").
extends: ps_joint_kinetic.yaml
name: ps_joint_kinetic_without_e19
description: PS kinetic law calibrated on 21, 23, 25, 27 uJ; 19 uJ predicted
holdout: ps_e19
