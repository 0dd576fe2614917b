rule filter:
    """Weights, sigma for the ESS target, pooled posterior of iteration i (history 0 .. i-1)."""
    input:
        case=case_file,
        simulated="results/{case}/iterations/{iteration}/simulated.h5",
        history=history,
    output:
        "results/{case}/iterations/{iteration}/analysed.h5",
    params:
        filter=config["filter"],
    log:
        "logs/filter/{case}/{iteration}.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/filter.py"


rule propose:
    """Fit the mixture to iteration i-1's weights and draw iteration i's samples (i >= 1)."""
    input:
        case=case_file,
        analysed=previous_analysed,
        history=propose_history,
    output:
        "results/{case}/iterations/{iteration}/samples.h5",
    wildcard_constraints:
        iteration=r"(?!000)\d{3}",
    params:
        filter=config["filter"],
        root_seed=root_seed,
    log:
        "logs/propose/{case}/{iteration}.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/propose.py"


rule posterior:
    """Final per-case outputs: calibration.h5 and the CSV tables."""
    input:
        case=case_file,
        raytrace="results/{case}/raytrace.h5",
        absorption="results/{case}/absorption_fit.h5",
        analysed=expand("results/{{case}}/iterations/{iteration}/analysed.h5", iteration=ITERATIONS),
        simulated=expand("results/{{case}}/iterations/{iteration}/simulated.h5", iteration=ITERATIONS),
    output:
        h5="results/{case}/calibration.h5",
        iterations="results/{case}/iterations.csv",
        posterior="results/{case}/posterior_summary.csv",
        predictive="results/{case}/predictive.csv",
        samples="results/{case}/samples.csv",
        rmse="results/{case}/rmse.csv",
        correlation="results/{case}/correlation.csv",
    params:
        filter=config["filter"],
        root_seed=root_seed,
        seed=config["seed"],
    log:
        "logs/posterior/{case}.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/posterior.py"
