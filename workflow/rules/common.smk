# Compose the Hydra config once, validate it, snapshot it, and derive every job's parameters.
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(workflow.basedir)))

from g2p import config as g2p_config
from g2p.experiments import spec as g2p_spec
from g2p.pipeline import snapshot_config, stage_params

CFG = g2p_config.load(config.get("overrides", []), conf_dir=config.get("conf_dir"))
snapshot_config(CFG, "data/config.yaml")

EXPERIMENTS = sorted(CFG["experiment"])
EVALUATION = [e for e in EXPERIMENTS if CFG["experiment"][e]["kind"] == "evaluation"]
MAIN_DURATION = float(CFG["main_map"]["babbling_duration"])
MAIN_SEED = 0


def n_shards(name):
    return len(g2p_spec.shards(CFG, name))


def shard_files(wildcards):
    return [f"data/runs/{wildcards.experiment}/shard_{i:03d}.parquet" for i in range(n_shards(wildcards.experiment))]


def params_of(*keys, **extra):
    """The config sections a job depends on, as one JSON string (Snakemake reruns on change)."""
    return stage_params(CFG, keys, extra)


def all_outputs():
    out = [f"data/metrics/{e}.parquet" for e in EVALUATION]
    out += refine_targets() + stats_targets() + figure_targets() + record_targets() + report_targets()
    out.append("reports/summary.md")
    return out
