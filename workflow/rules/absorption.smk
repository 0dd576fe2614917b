rule absorption_fit:
    """The absorption table the DEM uses (the optics fit, tabulated on a uniform grid)."""
    input:
        case=case_file,
        raytrace="results/{case}/raytrace.h5",
    output:
        h5="results/{case}/absorption_fit.h5",
        csv="results/{case}/absorption_fit.csv",
    params:
        table_points=config["raytrace"]["table_points"],
    log:
        "logs/absorption_fit/{case}.log",
    benchmark:
        "benchmarks/out/workflow/absorption_fit/{case}.tsv"
    conda:
        "../envs/sintercal.yaml"
    script:
        "../scripts/absorption_fit.py"
