# sintercal: calibrate the pair DEM of laser sintering against experiments (see docs/workflow.md).
# Thin entry point: configuration, rule files, targets.

configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/raytrace.smk"
include: "workflow/rules/calibrate.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/plots.smk"
include: "workflow/rules/export.smk"


rule all:
    input:
        final_outputs(),
    default_target: True
