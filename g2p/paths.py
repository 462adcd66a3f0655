"""Every artifact path of the pipeline, defined once.

Paths are relative to the working directory the pipeline runs in (`snakemake --directory`);
functions that read artifacts take a `root` and join it with these. The Snakemake rules build
their inputs and outputs from the same functions (with wildcard names such as "{experiment}"
passed through as strings), so a layout change is made here and nowhere else.
"""

from __future__ import annotations

from pathlib import Path

DATA = "data"
REPORTS = "reports"
CONFIG_SNAPSHOT = f"{DATA}/config.yaml"
CALIBRATION = f"{DATA}/calibration.json"   # mujoco.rollout us per step, measured in the same run
FIGURES = f"{REPORTS}/figures"
RECORDINGS = f"{REPORTS}/recordings"
REPORT_MD = f"{REPORTS}/report.md"
REPORT_FRONT_PAGE = f"{REPORTS}/report_front.html"   # report.md as the HTML report's front page
SUMMARY_MD = f"{REPORTS}/summary.md"
STATS_MD = f"{REPORTS}/stats.md"
ROBUSTNESS_MD = f"{REPORTS}/robustness.md"


def _shard(shard: int | str) -> str:
    return f"{shard:03d}" if isinstance(shard, int) else str(shard)


def babbling(duration: float | str, seed_key: int | str, inertia: str = "published") -> str:
    """Babbling samples of one learner (babbling duration s, seed key, link-inertia option)."""
    d = f"{duration:g}" if isinstance(duration, (int, float)) else duration
    return f"{DATA}/babbling/{inertia}/babble_{d}s_seed{seed_key}.parquet"


def inverse_map(duration: float | str, seed_key: int | str, inertia: str = "published") -> str:
    """The map trained on `babbling(duration, seed_key, inertia)`."""
    d = f"{duration:g}" if isinstance(duration, (int, float)) else duration
    return f"{DATA}/maps/{inertia}/map_{d}s_seed{seed_key}.safetensors"


def run_shard(experiment: str, shard: int | str) -> str:
    """Raw frame log of one shard of an experiment's runs."""
    return f"{DATA}/runs/{experiment}/shard_{_shard(shard)}.parquet"


def loss_shard(experiment: str, shard: int | str) -> str:
    """Loss curves of one refine shard's refits."""
    return f"{DATA}/training/{experiment}/shard_{_shard(shard)}.parquet"


def metrics(experiment: str) -> str:
    """One row per run, computed from the raw logs alone."""
    return f"{DATA}/metrics/{experiment}.parquet"


def stats(experiment: str) -> str:
    return f"{DATA}/stats/{experiment}.parquet"


def figure(name: str, fmt: str = "png") -> str:
    return f"{FIGURES}/{name}.{fmt}"


def recording_run(experiment: str, trial: int | str) -> str:
    return f"{RECORDINGS}/{experiment}/trial_{trial}.rrd"


def recording_summary(experiment: str) -> str:
    return f"{RECORDINGS}/{experiment}/summary.rrd"


def recording_digest(recording: str | Path) -> str:
    """The SHA-256 of a recording, written beside it (`sha256sum -c` reads it): a Rerun file has
    no checksum over its data, so this is what finds a damaged one."""
    return f"{recording}.sha256"


def robustness_root(seed: int | str) -> str:
    """The working directory of seed `seed`'s study in `snakemake robustness` (every path above, under it)."""
    return f"{DATA}/robustness/seed_{seed}"


def robustness_claims(seed: int | str) -> str:
    return f"{robustness_root(seed)}/claims.parquet"


def under(root: str | Path, rel: str) -> Path:
    """`rel` (one of the paths above) under a working directory `root`."""
    return Path(root) / rel


def recording_learner_run(experiment: str, trial: int | str, learner: int | str) -> str:
    """One trial of an evaluation experiment under another learner than the sample's."""
    return f"{RECORDINGS}/{experiment}/trial_{trial}_learner_{learner}.rrd"


def recording_refinement_run(experiment: str, trial: int | str, refinement: int | str) -> str:
    """One refinement of a learning study's trial (the default recording plays them all)."""
    return f"{RECORDINGS}/{experiment}/trial_{trial}_refinement_{refinement}.rrd"


def recording_babbling(duration: float | str, seed_key: int | str, inertia: str = "published") -> str:
    """The recording of `babbling(duration, seed_key, inertia)`."""
    d = f"{duration:g}" if isinstance(duration, (int, float)) else duration
    return f"{RECORDINGS}/babbling/{inertia}/babble_{d}s_seed{seed_key}.rrd"


def recording_training(duration: float | str, inertia: str = "published") -> str:
    """The map-training recording of every main-map learner babbled for `duration` s."""
    d = f"{duration:g}" if isinstance(duration, (int, float)) else duration
    return f"{RECORDINGS}/maps/{inertia}/maps_{d}s.rrd"
