# Calibration of each case: locally one job runs the whole filter (rule calibrate); with
# batch_size set (cluster profiles) each iteration is propose -> dem_batch jobs -> analyse, the
# checkpoint whose result decides whether another iteration follows (rule collect).

CALIBRATE_PARAMS = dict(filter=config["filter"], max_iterations=MAX_ITERATIONS,
                        root_seed=root_seed, seed=config["seed"],
                        table_points=config["raytrace"]["table_points"],
                        temperature_observable=config["temperature_observable"])

if not SPLIT:

    rule calibrate:
        """Run (or resume from its store) the filter of one case to the posterior and write the
        case's tables and posterior.nc (its figures: rule plot_case)."""
        input:
            case=case_file,
            material=case_material,
            data=case_data,
            warm=engine_warm,
            raytrace=lambda w: trace_files(w)["raytrace"],
            absorption=absorption_table,
        output:
            **case_output_files(),
        params:
            **CALIBRATE_PARAMS,
            store=lambda w: f"results/{w.case}/store",
        threads: 1
        priority: calibrate_priority if PRIORITY_FUNCTIONS else 0
        resources:
            runtime=60,
        message:
            "calibrating {wildcards.case}: one log line per iteration in {log}"
        log:
            "logs/calibrate/{case}.log",
        benchmark:
            "benchmarks/out/workflow/calibrate/{case}.tsv"
        script:
            "../scripts/calibrate.py"

else:

    rule propose:
        """Iteration i's samples: the initial design (i = 0) or draws from the mixture fitted to
        the analysed iteration i-1."""
        input:
            case=case_file,
            data=case_data,
            analysed=analysed_before,
        output:
            "results/{case}/steps/{iteration}/samples.h5",
        params:
            **CALIBRATE_PARAMS,
        log:
            "logs/propose/{case}/{iteration}.log",
        script:
            "../scripts/propose.py"

    rule dem_batch:
        """Simulate one batch of samples (rows params.rows) of one iteration."""
        input:
            case=case_file,
            material=case_material,
            samples="results/{case}/steps/{iteration}/samples.h5",
            absorption=absorption_table,
            warm=engine_warm,
        output:
            "results/{case}/steps/{iteration}/batch_{batch}.h5",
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
        script:
            "../scripts/dem_batch.py"

    checkpoint analyse:
        """Gather an iteration's batches and weight it; whether the run goes on is read from
        this file (sintercal.pipeline.is_final)."""
        input:
            case=case_file,
            samples="results/{case}/steps/{iteration}/samples.h5",
            batches=iteration_batches,
            history=analysed_before,
        output:
            "results/{case}/steps/{iteration}/analysed.h5",
        params:
            **CALIBRATE_PARAMS,
        log:
            "logs/analyse/{case}/{iteration}.log",
        script:
            "../scripts/analyse.py"

    rule collect:
        """The analysed iterations of a finished split run as the case's store, and its outputs
        (the same writer as the local rule calibrate; its figures: rule plot_case)."""
        input:
            case=case_file,
            material=case_material,
            analysed=analysed_chain,
            raytrace=lambda w: trace_files(w)["raytrace"],
            absorption=absorption_table,
        output:
            **case_output_files(),
        params:
            **CALIBRATE_PARAMS,
            store=lambda w: f"results/{w.case}/store",
        log:
            "logs/collect/{case}.log",
        script:
            "../scripts/collect.py"
