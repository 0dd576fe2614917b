# Opt-in: a calibrated case as a MercuryDPM driver directory (docs/export.md). Not part of `all`;
# ask for it with `snakemake --cores 1 mercurydpm_exports` or `results/<case>/mercurydpm`.
import sys


#: cases whose contact law MercuryDPM can run (the kinetic law is refused by the export)
EXPORT_CASES = [name for name, case in CASES.items() if case.contact.law in ("mercurydpm", "mercurydpm_stable")]


rule export_mercurydpm:
    """The MercuryDPM drivers, CMake entry, parameter file (median and 10 draws) and README of a case,
    its time step checked with our engine."""
    input:
        case=case_file,
        summary="results/{case}/posterior_summary.csv",
        posterior="results/{case}/posterior.nc",
        calibration="results/{case}/calibration.h5",
    output:
        directory("results/{case}/mercurydpm"),
    params:
        draws=10,
        python=sys.executable,
    log:
        "logs/export/{case}.log",
    shell:
        '"{params.python}" -m sintercal.cli export mercurydpm results/{wildcards.case} --case {input.case} '
        '--out {output} --draws {params.draws} > {log} 2>&1'


rule mercurydpm_exports:
    """Every exportable case of the configuration as a MercuryDPM driver directory."""
    input:
        [f"results/{name}/mercurydpm" for name in EXPORT_CASES],
