#!/usr/bin/env bash
# "Submit" a Snakemake job script by running it in the background; print a job id as a scheduler
# would. Output goes to logs/local-cluster/<id>.log.
set -euo pipefail
jobscript="${@: -1}"
mkdir -p logs/local-cluster
nohup bash "$jobscript" > "logs/local-cluster/$$.log" 2>&1 &
echo "$!"
