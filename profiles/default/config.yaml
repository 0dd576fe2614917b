# Local runs: snakemake --workflow-profile profiles/default (used automatically when present).
cores: 2
printshellcmds: true
rerun-incomplete: true
keep-going: false
latency-wait: 5
show-failed-logs: true
