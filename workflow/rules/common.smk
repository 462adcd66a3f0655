# Compose the Hydra config once, validate it, snapshot it, and derive every job's parameters.
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(workflow.basedir)))

from g2p import config as g2p_config
from g2p import paths as g2p_paths
from g2p.experiments import spec as g2p_spec
from g2p.pipeline import snapshot_config, stage_params

try:  # a bad value stops here, before any job: only the message (key, allowed values), exit 2
    CFG = g2p_config.load(config.get("overrides", []), conf_dir=config.get("conf_dir"))
except g2p_config.ConfigError as exc:
    print(f"g2p config error: {exc}", file=sys.stderr)
    raise SystemExit(2)


# The resolved config snapshot is a job's output (rerun when the config's hash changes), so only a
# run that holds the lock writes it; a dry run, --unlock or a run refused by the lock leaves it be.
localrules: config_snapshot


rule config_snapshot:
    output:
        g2p_paths.CONFIG_SNAPSHOT,
    params:
        config_hash=g2p_config.config_hash(CFG),
    run:
        snapshot_config(CFG, output[0])


EXPERIMENTS = sorted(CFG["experiment"])
EVALUATION = [e for e in EXPERIMENTS if CFG["experiment"][e]["kind"] == "evaluation"]
LINK_INERTIA = ("published", "exact")


def n_shards(name):
    return len(g2p_spec.shards(CFG, name))


def shard_files(wildcards):
    return [g2p_paths.run_shard(wildcards.experiment, i) for i in range(n_shards(wildcards.experiment))]


def shard_maps(wildcards):
    """The main maps of the learners an evaluate shard runs (on its experiment's link inertia)."""
    shard = g2p_spec.shards(CFG, wildcards.experiment)[int(wildcards.shard)]
    inertia = g2p_spec.link_inertia(CFG, wildcards.experiment)
    return [g2p_spec.main_map_path(CFG, m, inertia) for m in shard.learners]


def params_of(*keys, **extra):
    """The config sections a job depends on, as one JSON string (Snakemake reruns on change)."""
    return stage_params(CFG, keys, extra)


def all_outputs():
    out = [g2p_paths.metrics(e) for e in EVALUATION]
    out += refine_targets() + stats_targets() + figure_targets() + record_targets() + report_targets() + html_targets()
    out += [g2p_paths.SUMMARY_MD, g2p_paths.CONFIG_SNAPSHOT]
    return out
