# Leave-one-pair-out check of pa12_isothermal_pooled: the shared parameters and the population spread
# are calibrated on the other three replicate pairs, and the pa12_r28p9 pair is predicted as a new pair
# of the population (its effect about the three pairs' mean drawn from N(0, tau^2 (1 + 1/3)) per draw), with the band of a new
# measurement, in results/pa12_isothermal_pooled_without_r28p9/holdout.csv (docs/calibration.md,
# "Pairs that differ").
extends: pa12_isothermal_pooled.yaml
name: pa12_isothermal_pooled_without_r28p9
description: Isothermal PA12 replicates pooled, calibrated without pa12_r28p9; that pair predicted as a new one
holdout: pa12_r28p9
predict: []                         # the pairs never measured: predicted by the full pooled case
