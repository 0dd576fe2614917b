"""sintercal.calibration: the iterative Bayesian filter (GrainLearning's method, defects fixed).

Independent of the DEM: it calibrates any batch model ``theta[N, p] -> curves``. See
``docs/calibration.md`` for the method, the settings and the HDF5 layout.
"""

# Names load their module on first use (PEP 562): a job that needs a table helper does not pay
# for the filter's imports (scikit-learn, scipy.stats).
_HOME = {name: module for module, names in {
    "filter": ("IterativeFilter", "analyse", "filter_step", "iteration_line", "iteration_seeds",
        "propose", "start"),
    "likelihood": ("FailedSampleWarning", "Misfit", "compute_misfit", "covariance_matrices",
        "interpolate_curves", "log_likelihood_steps", "unit_variances"),
    "noise": ("NoiseModel",),
    "observations": ("Experiment", "Observations"),
    "posterior": ("BoundPileUpWarning", "PosteriorSummary", "deterministic_mixture_log_weights",
        "summarize", "weighted_quantiles"),
    "proposal": ("Mixture", "draw_samples", "fit_proposal", "log_proposal_density"),
    "record": ("IterationRecord",),
    "settings": ("FilterSettings",),
    "sigma": ("SigmaSolution", "solve_sigma"),
    "space": ("Parameter", "ParameterSpace", "initial_samples"),
    "store": ("DirectoryStore", "read_metadata", "read_records", "write_metadata", "write_record"),
    "summary": ("column_name", "correlation_table", "evidence_table", "iterations_table", "pooled",
        "posterior_table", "predictive_table", "rmse_table", "samples_table"),
    "tempering": ("log_evidence", "solve_beta"),
    "weights": ("effective_sample_size", "normalize_log_weights", "sequential_weights"),
}.items() for name in names}

__all__ = sorted(_HOME)


def __getattr__(name):
    if name not in _HOME:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from importlib import import_module

    value = getattr(import_module(f".{_HOME[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted({*globals(), *_HOME})
