# Exercises the cluster code path on one machine: each job is "submitted" with the
# cluster-generic executor, whose submit command just runs the generated job script locally.
#   snakemake --workflow-profile profiles/local-cluster --configfile config/test.yaml
executor: cluster-generic
cluster-generic-submit-cmd: "profiles/local-cluster/submit.sh"
jobs: 2
latency-wait: 5
rerun-incomplete: true
show-failed-logs: true
default-resources:
  runtime: 30
  mem_mb: 1000
