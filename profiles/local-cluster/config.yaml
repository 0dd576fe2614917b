# Exercises the cluster code path on one machine: each job is "submitted" with the
# cluster-generic executor, whose submit command just runs the generated job script locally.
#   snakemake --workflow-profile profiles/local-cluster --configfile config/test.yaml
executor: cluster-generic
cluster-generic-submit-cmd: "profiles/local-cluster/submit.sh"
jobs: 2
latency-wait: 5
# jobs here finish in seconds on this machine: poll their status every second, not every 10 s
# (snakemake's default, right for a real scheduler, which the slurm profile keeps)
seconds-between-status-checks: 1
rerun-incomplete: true
show-failed-logs: true
default-resources:
  runtime: 30
  mem_mb: 1000
