# The figures, each in a job of its own drawn from the tables the other rules wrote: the table
# jobs never import matplotlib, and a figure that fails loses no table (rerunning draws it alone).


rule plot_case:
    """A case's predictive band, corner plot, beta/ESS per iteration and absorption table."""
    input:
        case=case_file,
        predictive="results/{case}/predictive.csv",
        samples="results/{case}/samples.csv",
        iterations="results/{case}/iterations.csv",
        h5="results/{case}/calibration.h5",
        raytrace_csv=lambda w: trace_files(w)["raytrace_csv"],
    output:
        **PLOT_OUTPUTS,
    log:
        "logs/plot_case/{case}.log",
    script:
        "../scripts/plot_case.py"


rule plot_holdout:
    """A hold-out case's left-out experiment against its prediction."""
    input:
        "results/{case}/holdout.csv",
    output:
        report("results/{case}/plots/holdout.png", caption="../report/holdout.rst",
               category="Hold-out", labels={"case": "{case}", "figure": "hold-out"}),
    log:
        "logs/plot_holdout/{case}.log",
    script:
        "../scripts/plot_holdout.py"


rule plot_predictions:
    """A case's pairs never measured, predicted."""
    input:
        "results/{case}/predictions.csv",
    output:
        report("results/{case}/plots/predictions.png", caption="../report/predictions.rst",
               category="Predictions", labels={"case": "{case}", "figure": "predictions"}),
    log:
        "logs/plot_predictions/{case}.log",
    script:
        "../scripts/plot_predictions.py"


rule plot_summary:
    """One page across cases, and every parameter against E_in."""
    input:
        posteriors=expand("results/{case}/posterior_summary.csv", case=CASES),
        predictive=expand("results/{case}/predictive.csv", case=CASES),
        energy=f"{SUMMARY_DIR}/parameters_vs_energy.csv",
    output:
        summary=report(f"{SUMMARY_DIR}/summary.png", caption="../report/summary.rst",
                       category="Summary", labels={"figure": "all cases"}),
        energy=report(f"{SUMMARY_DIR}/parameters_vs_energy.png",
                      caption="../report/parameters_vs_energy.rst", category="Summary",
                      labels={"figure": "parameters against E_in"}),
    params:
        cases=list(CASES),
    log:
        f"{SUMMARY_LOGS}/plot_summary.log",
    script:
        "../scripts/plot_summary.py"
