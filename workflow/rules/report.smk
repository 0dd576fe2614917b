rule summarize:
    """Table 5 across cases (tidy: one row per case and parameter)."""
    input:
        cases=[CASE_DIR / f"{c}.yaml" for c in CASES],
        posteriors=expand("results/{case}/posterior_summary.csv", case=CASES),
    output:
        "results/table5.csv",
    log:
        "logs/summarize.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/summarize.py"


rule plots:
    """Figures of one case: predictive, corner, sigma/ESS per iteration, absorption."""
    input:
        case=case_file,
        predictive="results/{case}/predictive.csv",
        samples="results/{case}/samples.csv",
        iterations="results/{case}/iterations.csv",
        raytrace="results/{case}/raytrace.csv",
        absorption="results/{case}/absorption_fit.csv",
    output:
        predictive="results/{case}/plots/predictive.png",
        corner="results/{case}/plots/corner.png",
        iterations="results/{case}/plots/iterations.png",
        absorption="results/{case}/plots/absorption.png",
    log:
        "logs/plots/{case}.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/plots.py"


rule summary_plot:
    """One page across cases."""
    input:
        posteriors=expand("results/{case}/posterior_summary.csv", case=CASES),
        predictive=expand("results/{case}/predictive.csv", case=CASES),
    output:
        "results/summary.png",
    params:
        cases=list(CASES),
    log:
        "logs/summary_plot.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/summary_plot.py"
