# The run's summaries read a few tables each: on a cluster they run where Snakemake runs (a
# queue would delay them longer than they take); every per-case job is submitted.
localrules:
    summarize,
    model_comparison,
    plot_summary,


rule summarize:
    """Table 5 across cases (tidy: one row per case and parameter) and each parameter against
    E_in (their figures: rule plot_summary)."""
    input:
        cases=[CASE_DIR / f"{c}.yaml" for c in CASES],
        posteriors=expand("results/{case}/posterior_summary.csv", case=CASES),
        energy=expand("results/{case}/energy.csv", case=CASES),
        rmse=expand("results/{case}/rmse.csv", case=CASES),
    output:
        table5=report(f"{SUMMARY_DIR}/table5.csv", caption="../report/table5.rst", category="Summary",
                      labels={"table": "Table 5"}),
        energy=report(f"{SUMMARY_DIR}/parameters_vs_energy.csv", caption="../report/parameters_vs_energy.rst",
                      category="Summary", labels={"table": "parameters against E_in"}),
    params:
        cases=list(CASES),
    log:
        f"{SUMMARY_LOGS}/summarize.log",
    script:
        "../scripts/summarize.py"


rule holdout:
    """A hold-out case's left-out experiment predicted from its posterior (5-95 % band; its
    figure: rule plot_holdout)."""
    input:
        case=case_file,
        material=case_material,
        data=case_data,
        samples="results/{case}/samples.csv",
        absorption=absorption_table,
        warm=engine_warm,
    output:
        table=report("results/{case}/holdout.csv", caption="../report/holdout.rst",
                     category="Hold-out", labels={"case": "{case}", "table": "hold-out"}),
    params:
        temperature_observable=config["temperature_observable"],
        seed=root_seed,
    log:
        "logs/holdout/{case}.log",
    script:
        "../scripts/holdout.py"


rule predict:
    """A case's pairs never measured (predict:) predicted from its posterior (5-95 % bands; their
    figure: rule plot_predictions)."""
    input:
        case=case_file,
        material=case_material,
        data=case_data,
        samples="results/{case}/samples.csv",
        absorption=absorption_table,
        warm=engine_warm,
    output:
        table=report("results/{case}/predictions.csv", caption="../report/predictions.rst",
                     category="Predictions", labels={"case": "{case}", "table": "predictions"}),
    params:
        temperature_observable=config["temperature_observable"],
        seed=root_seed,
    log:
        "logs/predict/{case}.log",
    script:
        "../scripts/predict.py"


rule model_comparison:
    """Log evidence, fit RMSE and hold-out RMSE of every case, one row each."""
    input:
        cases=[CASE_DIR / f"{c}.yaml" for c in CASES],
        evidence=expand("results/{case}/evidence.csv", case=CASES),
        predictive=expand("results/{case}/predictive.csv", case=CASES),
        holdout=expand("results/{case}/holdout.csv", case=HOLDOUT_CASES),
    output:
        report(f"{SUMMARY_DIR}/model_comparison.csv", caption="../report/model_comparison.rst",
               category="Summary", labels={"table": "model comparison"}),
    log:
        f"{SUMMARY_LOGS}/model_comparison.log",
    script:
        "../scripts/model_comparison.py"
