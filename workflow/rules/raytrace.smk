localrules:
    warm_numba,


rule warm_numba:
    """Compile the engine and tracer kernels once (numba's on-disk cache), before any parallel job."""
    input:
        cases=[str(CASE_DIR / f"{c}.yaml") for c in CASES],
    output:
        NUMBA_WARM,
    log:
        "logs/warm_numba.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/warm_numba.py"


rule raytrace:
    """Absorbed fractions e1, e2 of the doublet on a uniform grid of r = delta/(2R)."""
    input:
        case=case_file,
        warm=NUMBA_WARM,
    output:
        h5="results/{case}/raytrace.h5",
        csv="results/{case}/raytrace.csv",
    params:
        raytrace=config["raytrace"],
        seed=config["seed"],
    log:
        "logs/raytrace/{case}.log",
    benchmark:
        "benchmarks/out/workflow/raytrace/{case}.tsv"
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/raytrace.py"
