# Overlay for the model comparison (README, "Which model"): the paper's law and the kinetic law on
# every experiment, the joint PS calibrations, and the five PS leave-one-out predictions; the four
# isothermal PA12 replicate pairs pooled (one fluidity, a per-pair effect, a calibrated spread) and
# their four leave-one-pair-out predictions of a new pair; the PS kinetic joint case pooled the same
# way (a per-pair viscosity effect) and its five leave-one-pair-out predictions.
#   snakemake --cores 2 --configfile config/comparison.yaml
# Writes results/model_comparison.csv beside every case's tables (and results/<case>/holdout.csv
# for the *_without_* cases). Up to 250 iterations: the kinetic PS 25 uJ posterior needs about 230
# to reach beta = 1 with its posterior ESS (the default run's cases need fewer than 50).
iterations: 250
cases: [pa12_e192, pa12_e192_kinetic,
        ps_e19, ps_e21, ps_e23, ps_e25, ps_e27,
        ps_e19_kinetic, ps_e21_kinetic, ps_e23_kinetic, ps_e25_kinetic, ps_e27_kinetic,
        ps_joint, ps_joint_kinetic,
        ps_joint_kinetic_without_e19, ps_joint_kinetic_without_e21, ps_joint_kinetic_without_e23,
        ps_joint_kinetic_without_e25, ps_joint_kinetic_without_e27,
        pa12_isothermal_pooled, pa12_isothermal_pooled_without_r25p8, pa12_isothermal_pooled_without_r28p9,
        pa12_isothermal_pooled_without_r30p4, pa12_isothermal_pooled_without_r32p1,
        pa12aged_isothermal_pooled,
        ps_joint_kinetic_pooled, ps_joint_kinetic_pooled_without_e19, ps_joint_kinetic_pooled_without_e21,
        ps_joint_kinetic_pooled_without_e23, ps_joint_kinetic_pooled_without_e25,
        ps_joint_kinetic_pooled_without_e27]
