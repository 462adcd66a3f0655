# g2p: reproduce "Simple Kinematic Feedback Enhances Autonomous Learning in Bio-Inspired
# Tendon-Driven Systems" in MuJoCo. Snakemake owns files and job order; Hydra owns parameters.
#   snakemake --cores all all
#   snakemake --cores all all --config overrides='["preset=quick"]'
from snakemake.utils import min_version

min_version("9.0")


# Snakemake's config holds only Hydra overrides (`--config overrides='[...]'`); every
# parameter lives in conf/.
include: "workflow/rules/common.smk"
include: "workflow/rules/config.smk"
include: "workflow/rules/maps.smk"
include: "workflow/rules/evaluate.smk"
include: "workflow/rules/refine.smk"
include: "workflow/rules/stats.smk"
include: "workflow/rules/figures.smk"
include: "workflow/rules/record.smk"
include: "workflow/rules/report.smk"
include: "workflow/rules/html.smk"


report: "workflow/report/workflow.rst"


rule all:
    input:
        all_outputs(),
    default_target: True
