# Leave-one-out check of ps_joint_kinetic (an extrapolation in energy): the shared material parameters are
# calibrated on the other four energies and the 27 uJ experiment is predicted from their posterior,
# with its 5-95 % band, in results/ps_joint_kinetic_without_e27/holdout.csv (docs/calibration.md,
# "Hold-out prediction").
extends: ps_joint_kinetic.yaml
name: ps_joint_kinetic_without_e27
description: PS kinetic law calibrated on 19, 21, 23, 25 uJ; 27 uJ predicted
holdout: ps_e27
