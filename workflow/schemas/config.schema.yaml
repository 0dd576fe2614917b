$schema: "https://json-schema.org/draft/2020-12/schema"
title: sintercal workflow configuration
description: >-
  Global settings of the calibration pipeline (config/config.yaml plus --configfile overlays).
  Case physics lives in config/cases/<case>.yaml and is validated by sintercal.config.load_case.
type: object
additionalProperties: false
properties:
  cases:
    description: Names of the cases to calibrate; each is a file <case_dir>/<name>.yaml.
    type: array
    minItems: 1
    uniqueItems: true
    items: {type: string, pattern: "^[a-z0-9_]+$"}
    default: [pa12_e192, ps_e19, ps_e21, ps_e23, ps_e25, ps_e27]
  case_dir:
    description: Directory of the case files, relative to the working directory.
    type: string
    default: config/cases
  seed:
    description: >-
      Root seed. Every job's seed derives from it and (case, iteration, batch) through
      numpy SeedSequence; same seed => identical results. An integer in [0, 2^63 - 1]: it is
      stored as a 64-bit integer in the HDF5 and NetCDF outputs.
    type: integer
    minimum: 0
    maximum: 9223372036854775807
    default: 0
  iterations:
    description: >-
      Most filter iterations per case. A bayesian case stops as soon as its tempering reaches
      beta = 1 with the posterior ESS floor (filter.posterior_ess); one that needs more says so in
      its log and tables (at_posterior / converged False). A grainlearning case runs exactly this
      many (paper 6).
    type: integer
    minimum: 1
    maximum: 999
    default: 50
  batch_size:
    description: >-
      null (local default): one job per case runs its whole filter in one process and resumes
      from its store after a kill. An integer (cluster profiles): each iteration's samples are
      simulated by dem_batch jobs of this many samples, the iterations chained by a checkpoint.
      Both give identical results.
    type: [integer, "null"]
    minimum: 1
    default: null
  temperature_observable:
    description: How the simulated pair temperature is compared with the measured one.
    enum: [mean, max, particle1, particle2]
    default: mean
  filter:
    description: Settings of the iterative Bayesian filter (sintercal.calibration.FilterSettings).
    type: object
    additionalProperties: false
    default: {}
    properties:
      n_samples:
        description: Samples per iteration N (exactly N every iteration; paper 80).
        type: integer
        minimum: 2
        default: 80
      ess_target:
        description: >-
          Target normalised effective sample size of each iteration (paper 0.3): it picks the
          next tempering exponent beta (bayesian) or sigma (grainlearning).
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.3
      posterior_ess:
        description: >-
          Bayesian cases: once beta = 1, iterations go on until the pooled effective sample size
          of the posterior reaches this many samples.
        type: number
        minimum: 1
        default: 200
      max_num_components:
        description: Maximum number of Gaussian-mixture components of the proposal (paper 2).
        type: integer
        minimum: 1
        default: 2
      covariance_type:
        description: Covariance of the mixture components (paper full).
        enum: [full, tied, diag, spherical]
        default: full
      n_init:
        description: Initialisations of the mixture fit.
        type: integer
        minimum: 1
        default: 1
      weight_concentration_prior:
        description: Dirichlet concentration of the mixture weights; null means 1/K.
        type: [number, "null"]
        exclusiveMinimum: 0
        default: null
      cov_scale:
        description: Covariance scaling S_t, max (scale with max, as the paper) or per_step.
        enum: [max, per_step]
        default: max
      sigma_tol:
        description: Converged when sigma falls below this.
        type: number
        exclusiveMinimum: 0
        default: 0.001
      mean_tol:
        description: ... or when the posterior mean moves less than this (unit coordinates).
        type: number
        exclusiveMinimum: 0
        default: 0.001
      initial_design:
        description: Scrambled quasi-random design of iteration 0.
        enum: [halton, sobol]
        default: halton
      first_design:
        description: >-
          Iteration 0 of a pooled case (a population): uniform on the box, or a draw of the
          population prior (bounded pooled weights; docs/calibration.md "Pairs that differ").
        enum: [uniform, prior]
        default: uniform
  raytrace:
    description: >-
      Ray tracing of the doublet (sintercal.optics.sweep_absorption over the optics' default overlap
      grid, dense near contact) and the table the DEM interpolates.
    type: object
    additionalProperties: false
    default: {}
    properties:
      n_rays:
        description: Seed rays per overlap ratio; null takes the case's absorption.rays.
        type: [integer, "null"]
        minimum: 1
        default: null
      method:
        description: Tracer (exact union intersections or the reference's fixed-step marching); null takes the case's absorption.method.
        enum: [exact, marching, null]
        default: null
      sampling:
        description: Beam sampling, scrambled sobol or uniform random points.
        enum: [sobol, random]
        default: sobol
      check_convergence:
        description: Repeat every point with twice the rays and warn when the curve changes by more than the optics tolerance.
        type: boolean
        default: true
      table_points:
        description: Points of the uniform r = delta/(2R) table tabulated from the fit for the DEM.
        type: integer
        minimum: 2
        default: 2001
  plots:
    description: Draw the figures (PNG) under results/{case}/plots and results/summary.png.
    type: boolean
    default: true
