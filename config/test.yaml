# Tiny overlay for tests and CI: snakemake --configfile config/test.yaml
# (merged over config/config.yaml; lists are replaced, mappings merged).
cases: [pa12_e192, ps_e19]
iterations: 3                 # 3, not 2: iteration 2 is the first whose proposal pools earlier iterations
batch_size: 4
filter:
  n_samples: 8
raytrace:
  n_rays: 1000
  check_convergence: false
