# Compose the Hydra config once, validate it, snapshot it, and derive every job's parameters.
import json
import mimetypes
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

sys.path.insert(0, str(Path(workflow.basedir)))

from g2p import config as g2p_config
from g2p import paths as g2p_paths
from g2p.artifacts import parquet as g2p_parquet
from g2p.experiments import spec as g2p_spec
from g2p import pipeline as g2p_pipeline
from g2p.pipeline import JobConfig
from g2p.pipeline import malloc_environment, numerics_environment, snapshot_config, stage_params
from g2p.record import settings as g2p_record
from g2p.report import build as g2p_report
from g2p.report import html as g2p_html
from g2p.report import robustness as g2p_robustness
from g2p.report.settings import load_settings as load_report_settings

try:  # a bad value stops here, before any job: only the message (key, allowed values), exit 2
    g2p_config.check_snakemake_config(config, sys.argv)
    CFG = g2p_config.load(config.get("overrides", []), conf_dir=config.get("conf_dir"))
except g2p_config.ConfigError as exc:
    print(f"g2p config error: {exc}", file=sys.stderr)
    raise SystemExit(2)

# A working directory run with another config: say so before Snakemake reruns or reports anything
# (once, in the process the user started: not in a job's, nor in a robustness member's, whose
# seed differs from the snapshot's by design).
# `snakemake --report` of another config's run is refused: Snakemake would fail on the first output
# that run did not make, after dozens of warnings, or describe that run under this config.
_REPORTING = any(a == "--report" or a.startswith("--report=") for a in sys.argv)
# `snakemake --unlock` touches no output: no note (its README line passes no overrides)
_UNLOCKING = "--unlock" in sys.argv
if workflow.is_main_process and not config.get(g2p_robustness.MEMBER_KEY) and not _UNLOCKING:
    _note = g2p_pipeline.earlier_run_note(CFG, g2p_paths.CONFIG_SNAPSHOT, report=_REPORTING)
    if _note:
        print(_note, file=sys.stderr)
        if _REPORTING:
            raise SystemExit(2)

# Rerun recordings are binary: `snakemake --report` embeds them as downloads of this type (without
# it, it warns once per .rrd and labels them text/plain).
mimetypes.add_type("application/octet-stream", ".rrd")

# Every job inherits this process's environment (locally and through a cluster submission).
os.environ.update(malloc_environment(CFG))
os.environ.update(numerics_environment(CFG))  # the same kernels on every machine (conf: numerics.isa)


EXPERIMENTS = sorted(CFG["experiment"])
EVALUATION = [e for e in EXPERIMENTS if CFG["experiment"][e]["kind"] == "evaluation"]
LINK_INERTIA = ("published", "exact")


def n_shards(name):
    return len(g2p_spec.shards(CFG, name))


def shard_files(wildcards):
    return [g2p_paths.run_shard(wildcards.experiment, i) for i in range(n_shards(wildcards.experiment))]


def shard_sources(wildcards):
    """The raw shards of other experiments holding the runs an evaluate shard shares
    (spec.borrowed_conditions): stored there once, read from there (g2p.artifacts.runs)."""
    return sources_of(wildcards.experiment, int(wildcards.shard))


def sources_of(name, shard):
    srcs = g2p_spec.source_shards(CFG, name, shard) if name in EVALUATION else {}
    return {src: [g2p_paths.run_shard(src, i) for i in idx] for src, idx in srcs.items()}


def with_sources(name, shards):
    """Raw shards `shards` of experiment `name` and the shards they read shared runs from: what a
    reader of those shards needs (metrics, figures, recordings)."""
    out = [g2p_paths.run_shard(name, i) for i in shards]
    for i in shards:
        out += [p for ps in sources_of(name, i).values() for p in ps if p not in out]
    return out


def shard_maps(wildcards):
    """The main maps of the learners an evaluate shard runs (on its experiment's link inertia)."""
    shard = g2p_spec.shards(CFG, wildcards.experiment)[int(wildcards.shard)]
    inertia = g2p_spec.link_inertia(CFG, wildcards.experiment)
    return [g2p_spec.main_map_path(CFG, m, inertia) for m in shard.learners]


def job_resources(rule, **size):
    """What a job of `rule` asks its executor for (conf/resources; `g2p.pipeline.job_resources`)."""
    return g2p_pipeline.job_resources(CFG, rule, **size)


def params_of(*keys, **extra):
    """The config sections a job depends on, as one JSON string (Snakemake reruns on change)."""
    return stage_params(CFG, keys, extra)


def all_outputs():
    out = [g2p_paths.metrics(e) for e in EVALUATION]
    out += refine_targets() + stats_targets() + figure_targets() + record_targets() + report_targets() + html_targets()
    out += [g2p_paths.SUMMARY_MD, g2p_paths.CONFIG_SNAPSHOT]
    return out + intermediate_outputs()


def intermediate_outputs():
    """Every file the study's results are computed from: the main learners' babbling and maps, the
    raw shards and the refinement loss tables. `all` asks for them too, so one lost after the
    tables that read it were made (a job killed after Snakemake removed its old outputs, say) is
    made again, and what reads it with it, rather than Snakemake seeing nothing to do."""
    out = []
    for inertia in sorted({g2p_spec.link_inertia(CFG, e) for e in EVALUATION}):
        for m in range(int(CFG["main_map"]["learners"])):
            out += [g2p_spec.main_babbling_path(CFG, m, inertia), g2p_spec.main_map_path(CFG, m, inertia)]
    for e in EVALUATION + REFINEMENT:
        out += [g2p_paths.run_shard(e, i) for i in range(n_shards(e))]
    for e in REFINEMENT:
        out += [g2p_paths.loss_shard(e, i) for i in range(n_shards(e))]
    return out


# ---- refine.smk's helpers
REFINEMENT = [e for e in EXPERIMENTS if CFG["experiment"][e]["kind"] == "refinement"]


def refine_targets():
    return [g2p_paths.metrics(e) for e in REFINEMENT]


# ---- stats.smk's helpers
STATS_EXPERIMENT = CFG["stats"]["experiment"]


def stats_targets():
    if STATS_EXPERIMENT not in CFG["experiment"]:
        return []
    return [g2p_paths.stats(STATS_EXPERIMENT), g2p_paths.STATS_MD]


# ---- figures.smk's helpers


FIG = CFG["figures"]
FIG_SINGLE = FIG["experiments"]
FIG_SAMPLE_RUNS = list(FIG["sample_runs"])


def metrics_file(name):
    return g2p_paths.metrics(name)


def has_metrics(name):
    """The experiment is configured and some stage (evaluate or refine) produces its metrics."""
    made = [metrics_file(e) for e in EVALUATION] + refine_targets()
    return name in CFG["experiment"] and metrics_file(name) in made


def figure_files(name):
    return [g2p_paths.figure(name, fmt) for fmt in ("png", "pdf")]


def sample_shard(name):
    """The raw shard holding the experiment's sample_trial (of learner figures.sample_learner)."""
    trial = int(CFG["experiment"][name].get("sample_trial", 0))
    return g2p_paths.run_shard(name, g2p_spec.shard_of(CFG, name, trial, int(FIG["sample_learner"])))


def sample_shared(name):
    """The shards the sample shard reads its shared runs from (g2p.artifacts.runs)."""
    trial = int(CFG["experiment"][name].get("sample_trial", 0))
    return with_sources(name, [g2p_spec.shard_of(CFG, name, trial, int(FIG["sample_learner"]))])[1:]


@dataclass
class Figure:
    """One figure: the g2p.figures function that draws it (`kind`), the experiments whose metrics
    it needs (it is made when any of them is), its inputs (name -> function giving the files),
    the config sections it reads, and its label and group in the HTML report."""

    kind: str
    label: str
    group: str
    needs: list
    inputs: dict
    sections: tuple = ()
    experiment: str = ""
    paper_figure: str = ""


def _metrics_of(names):
    return lambda: [metrics_file(e) for e in names if has_metrics(e)]


def _figure_table():
    t = {}
    single = {"error_vs_period": ("error vs cycle period (fig. 6)", ("reference", "plant", "task")),
              "error_vs_delay": ("error vs feedback delay (fig. 10)", ("plant",)),
              "pi_sensitivity": ("PI gain sensitivity", ()),
              "babbling_duration": ("babbling duration", ())}
    for kind, (label, sections) in single.items():
        e = FIG_SINGLE[kind]
        group = "Refinement" if kind == "babbling_duration" else "Evaluation"
        t[kind] = Figure(kind, label, group, [e], {"metrics": (lambda e=e: metrics_file(e))}, sections, e)
    e = FIG_SINGLE["posture"]
    t["posture"] = Figure("posture", "posture under a weight", "Evaluation", [e], {"raw": lambda e=e: sample_shard(e),
                          "shared": lambda e=e: sample_shared(e), "metrics": lambda e=e: metrics_file(e)}, ("task",), e)
    for e, spec in FIG["sample_runs"].items():
        t[f"sample_run_{e}"] = Figure("sample_run", f"sample run: {e}", "Evaluation", [e],
                                      {"raw": lambda e=e: sample_shard(e), "shared": lambda e=e: sample_shared(e)},
                                      ("plant", "task"), e,
                                      "" if spec["paper_figure"] is None else str(spec["paper_figure"]))
    tasks = [e for e, _ in FIG["across_tasks"]["experiments"]]
    ref = FIG["across_tasks"]["refinement"]["experiment"]
    t["across_tasks"] = Figure("across_tasks", "mean error across tasks (fig. 3)", "Evaluation", tasks + [ref],
                               {"metrics": _metrics_of(tasks), "refinement": _metrics_of([ref])},
                               ("reference", "experiment"))
    pop = [e for e, _ in FIG["learners"]["experiments"]]
    t["learners"] = Figure("learners", "population of learners", "Evaluation", pop, {"metrics": _metrics_of(pop)},
                           ("reference", "experiment", "seed", "report"))  # report.bootstrap: the tables' intervals
    for e in FIG["refinement_curves"]:
        t[f"refinement_{e}"] = Figure("refinement_curves", f"error per refinement: {e}", "Refinement", [e],
                                      {"metrics": lambda e=e: metrics_file(e)}, (), e)
    for e in FIG["last_refinement_box"]:
        tested = e == STATS_EXPERIMENT
        inputs = {"metrics": lambda e=e: metrics_file(e)}
        if tested:  # the statistics stage's p-values on the figure
            inputs["stats"] = lambda: [g2p_paths.stats(STATS_EXPERIMENT)] if stats_targets() else []
        t[f"last_refinement_{e}"] = Figure("last_refinement_box", f"last refinement: {e}", "Refinement", [e],
                                           inputs, ("stats",) if tested else (), e)
    return t


FIGURES = _figure_table()


def figure_targets():
    return [f for name, fig in FIGURES.items() if any(has_metrics(e) for e in fig.needs) for f in figure_files(name)]


def figure_inputs(wildcards):
    return {k: f() for k, f in FIGURES[wildcards.figure].inputs.items()}


def figure_config(wildcards):
    """The config sections the figure reads: compared in full for reruns, shown in the HTML
    report's job-parameters panel as their names and a hash (g2p.figures.render.JobConfig)."""
    fig = FIGURES[wildcards.figure]
    # a figure of several experiments reads only theirs: adding another experiment replots none of it
    return JobConfig.of(CFG, ("figures", "palette", *fig.sections), fig.experiment, fig.needs)


# ---- record.smk's helpers

RECORD_SAMPLE = g2p_record.sample_set(CFG)  # a bad record config fails here, before any job
# Experiments whose logs some rule of this workflow produces.
RECORDABLE = set(EVALUATION) | set(REFINEMENT)
MAIN_DURATION = float(CFG["main_map"]["babbling_duration"])
MAIN_INERTIA = g2p_spec.link_inertia(CFG)
SAMPLE_LEARNER = g2p_record.sample_learner(CFG)


def record_targets():
    runs = [g2p_paths.recording_run(e, t) for e, t, _ in RECORD_SAMPLE.runs if e in RECORDABLE]
    runs += [g2p_paths.recording_summary(e) for e in RECORD_SAMPLE.summaries if e in RECORDABLE]
    key = g2p_spec.main_seed_key(CFG, SAMPLE_LEARNER)
    return runs + [g2p_paths.recording_babbling(MAIN_DURATION, key, MAIN_INERTIA),
                   g2p_paths.recording_training(MAIN_DURATION, MAIN_INERTIA)]


def record_inputs(wildcards):
    """The raw-log shard holding the sample learner's trial, and a learning study's loss shards."""
    e, trial = wildcards.experiment, int(wildcards.trial)
    shard = g2p_spec.shard_of(CFG, e, trial, SAMPLE_LEARNER)
    out = {"runs": g2p_paths.run_shard(e, shard), "shared": with_sources(e, [shard])[1:]}
    if CFG["experiment"][e]["kind"] == "refinement":
        out["loss"] = g2p_paths.loss_shard(e, shard)
    return out


def drawing_params():
    """The record settings a recording's content depends on: not which runs are sampled, nor
    how the viewer is served, so changing those reruns nothing."""
    return {k: v for k, v in CFG["record"].items() if k not in ("sample", "view")}


def region_task():
    """The task section record_babbling reads: record.babbling.region_task's defaults alone."""
    name = CFG["record"]["babbling"]["region_task"]
    return {name: CFG["task"].get(name) or {}}


def sample_refinements(experiment):
    """Refinements a run recording plays: the sample's for learning studies, None (all) otherwise."""
    if CFG["experiment"][experiment]["kind"] != "refinement":
        return None
    return list(g2p_record.sample_refinements(CFG, experiment))


def main_learner_files(kind):
    keys = [g2p_spec.main_seed_key(CFG, m) for m in g2p_spec.learners(CFG)]
    return [getattr(g2p_paths, kind)(MAIN_DURATION, k, MAIN_INERTIA) for k in keys]


# ---- report.smk's helpers

REPORT = load_report_settings(CFG)  # a bad report config fails here, before any job


def _known_figures():
    """Every figure name the figure rule can make (the FIGURES table), whether or not this config does."""
    return set(FIGURES)


for _claim in REPORT.claims:
    _unknown = sorted(set(_claim.figures) - _known_figures())
    if _unknown:
        raise ValueError(f"config key report.claims.{_claim.id}.figures: {_unknown} are not figures of this workflow; "
                         f"allowed: {sorted(_known_figures())}")


def report_targets():
    return [g2p_paths.REPORT_MD]


def seed_claim_inputs(seed):
    """What seed `seed`'s claims read: its study's metrics, statistics and raw logs (the study
    itself for the config's own seed, else its module's, under data/robustness/seed_<s>)."""
    root = g2p_robustness.seed_root(CFG, seed)
    return [str(g2p_paths.under(root, p)) if root != "." else p for p in g2p_robustness.seed_targets(CFG)]


# ---- html.smk's helpers


def html_targets():
    return [g2p_html.FRONT_PAGE] if report_targets() else []


# `snakemake --report` embeds every recording as a download: a damaged one (its bytes against the
# SHA-256 written beside it, its Rerun trailer), or a damaged metrics or statistics table, is
# refused by name before any report is written.
if _REPORTING and workflow.is_main_process and not config.get(g2p_robustness.MEMBER_KEY):
    _damaged = [(p, why) for p in record_targets() if Path(p).is_file()
                and (why := g2p_record.recording_damage(p, need_digest=True))]
    for _p in [g2p_paths.metrics(e) for e in EXPERIMENTS] + [g2p_paths.stats(CFG["stats"]["experiment"])]:
        if Path(_p).is_file():
            try:
                g2p_parquet.read_table(_p)
            except g2p_parquet.CorruptArtifactError as _exc:
                _damaged.append((_p, _exc.what))  # every CorruptArtifactError is parquet.corrupt's
    if _damaged:
        _which = "; ".join(f"{p}: {why}" for p, why in _damaged)
        _remake = g2p_parquet.rebuild_command(" ".join(p for p, _ in _damaged))
        print(f"g2p error: {len(_damaged)} file(s) the report would ship or was computed from are damaged: {_which}. "
              f"Make them again with {_remake}, then report. No report written.", file=sys.stderr)
        raise SystemExit(2)
