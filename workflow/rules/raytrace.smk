localrules:
    warm_numba,


rule warm_numba:
    """Compile one kernel group (numba's on-disk cache) before any parallel job that uses it.

    Depends on the contact laws the group's kernels hold (sintercal.engine.warm.group_laws), not
    on the case files: editing, adding or leaving out a case does not rerun it. The script takes
    a scene to compile with from the run's cases (config `cases`).
    """
    output:
        "results/.numba/{kernels}.txt",
    params:
        laws=lambda w: group_laws(w.kernels),
    message:
        "compiling the {wildcards.kernels} kernels with numba (a first run only: up to a minute; "
        "cached afterwards)"
    log:
        "logs/warm_numba/{kernels}.log",
    script:
        "../scripts/warm_numba.py"


rule absorption:
    """Trace one material's doublet (e1, e2 vs r = delta/(2R)) and fit and tabulate the curve.

    One job per distinct (material optics, trace settings, seed, table points): every case with
    that spec shares the files (`trace_spec` in sintercal.io.absorption; the key names the spec).
    """
    input:
        warm=OPTICS_WARM,
    output:
        raytrace="results/materials/{material}/{trace}/raytrace.h5",
        raytrace_csv="results/materials/{material}/{trace}/raytrace.csv",
        h5="results/materials/{material}/{trace}/absorption_fit.h5",
        csv="results/materials/{material}/{trace}/absorption_fit.csv",
    params:
        spec=trace_params,
    log:
        "logs/absorption/{material}_{trace}.log",
    benchmark:
        "benchmarks/out/workflow/absorption/{material}_{trace}.tsv"
    script:
        "../scripts/absorption.py"
