# trackuq: when does a high-speed track stretch need maintenance?
# Lestoille, Soize & Funfschilling (2016), VSD 54(5). See README.md for the rule graph.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/line.smk"
include: "workflow/rules/local_model.smk"
include: "workflow/rules/dynamics.smk"
include: "workflow/rules/screening.smk"
include: "workflow/rules/campaign.smk"
include: "workflow/rules/output_noise.smk"
include: "workflow/rules/evolution.smk"
include: "workflow/rules/calibration.smk"


rule all:
    default_target: True
    input:
        get_final_outputs,
