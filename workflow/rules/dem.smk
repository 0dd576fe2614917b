rule sample:
    """Iteration 0: the scrambled quasi-random initial design."""
    input:
        case=case_file,
        data=case_data,
    output:
        "results/{case}/iterations/000/samples.h5",
    params:
        filter=config["filter"],
        root_seed=root_seed,
    log:
        "logs/sample/{case}.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/sample.py"


rule dem_batch:
    """Simulate one batch of samples (rows params.rows) of one iteration."""
    input:
        case=case_file,
        samples="results/{case}/iterations/{iteration}/samples.h5",
        absorption="results/{case}/absorption_fit.h5",
        warm=NUMBA_WARM,
    output:
        "results/{case}/iterations/{iteration}/batch_{batch}.h5",
    params:
        rows=batch_rows,
        temperature_observable=config["temperature_observable"],
    threads: 1
    resources:
        runtime=30,
    log:
        "logs/dem_batch/{case}/{iteration}_{batch}.log",
    benchmark:
        "benchmarks/out/workflow/dem_batch/{case}/{iteration}_{batch}.tsv"
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/dem_batch.py"


rule gather:
    """Merge an iteration's batches into one record (samples + simulated curves)."""
    input:
        case=case_file,
        samples="results/{case}/iterations/{iteration}/samples.h5",
        batches=expand("results/{{case}}/iterations/{{iteration}}/batch_{batch}.h5", batch=BATCHES),
    output:
        "results/{case}/iterations/{iteration}/simulated.h5",
    log:
        "logs/gather/{case}/{iteration}.log",
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/gather.py"
