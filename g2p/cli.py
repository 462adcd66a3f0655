"""The `g2p` command: demo, bench, compare, record and view (the pipeline itself runs with `snakemake`)."""

from __future__ import annotations

import argparse
import os
import sys


def add_port_options(parser: argparse.ArgumentParser) -> None:
    """The web viewer's two ports (`g2p view`, the screenshot), in place of `record.view`'s."""
    parser.add_argument("--port", type=int, default=None,
                        help="the web viewer's port, where the browser opens it (default record.view.web_viewer_port)")
    parser.add_argument("--grpc-port", type=int, default=None,
                        help="the port the recording streams from (default record.view.grpc_port)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="g2p", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="babble, train a map, run random cyclical tasks open- and closed-loop "
                                    "(conf/demo; about half a minute)")
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. seed=3 demo.tasks=10")

    p = sub.add_parser("bench", help="physics, evaluation and training throughput against mujoco.rollout and "
                                     "the FLOP count (conf/bench)")
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. bench.trials=10")

    p = sub.add_parser("record", help="rebuild a Rerun recording (.rrd) of a run from the Parquet logs")
    p.add_argument("experiment", help="an experiment of the run (conf/experiment), e.g. cyclical")
    p.add_argument("--trial", type=int, default=0, help="the task (trial) to record; a refinement study's learner "
                                                         "(default 0)")
    p.add_argument("--learner", type=int, default=None,
                   help="evaluation experiments: which learner's map (default record.sample.learner)")
    p.add_argument("--refinement", type=int, default=None,
                   help="refinement studies: that refinement only (default the sampled ones, record.sample)")
    p.add_argument("--data", default="data", help="the pipeline's data folder (default data)")
    p.add_argument("--out", default=None, help="output .rrd path (default the pipeline's, "
                                               "reports/recordings/EXPERIMENT/trial_N.rrd; "
                                               "trial_N_learner_M.rrd for another --learner)")

    p = sub.add_parser("compare", help="the paper's statistics (ANOVA, Wilcoxon, paired t) on per-trial errors "
                                       "from a CSV or Parquet file: long (columns trial, controller, map, "
                                       "error) or wide (a column per input, e.g. closed/cl_map), optionally "
                                       "with a refinement column")
    p.add_argument("file", help="a .csv or .parquet table of per-trial errors (README: the two layouts)")
    p.add_argument("--unit", default="rad", help="the unit of the file's errors: rad (default) or deg; the "
                                                 "printout's means and intervals are in it")
    p.add_argument("--pair", nargs=2, action="append", metavar=("A", "B"), default=None,
                   help="compare input A with input B (each controller/map, as the file names it: e.g. --pair "
                        "closed/main open/main) instead of conf/stats's pairs; repeat for more pairs")
    p.add_argument("overrides", nargs="*", default=[],  # a default: argparse then lists it as optional
                   help="optional stats.* overrides, e.g. stats.n_boot=2000")

    p = sub.add_parser("view", help="open a recording (or record a run first) in the Rerun viewer")
    p.add_argument("target", help="an .rrd file, or EXPERIMENT[/TRIAL] to record first")
    p.add_argument("--data", default="data", help="the pipeline's data folder, for EXPERIMENT[/TRIAL] (default data)")
    add_port_options(p)

    args, extra = parser.parse_known_args(argv)
    extra = [x for x in extra if x != "--"]  # `--` ends the options; what follows are overrides
    if extra and hasattr(args, "overrides") and not any(x.startswith("-") for x in extra):
        args.overrides += extra  # overrides after an option: `g2p compare FILE --unit deg stats.n_boot=2000`
    elif extra:
        sub.choices[args.command].error(f"unrecognized arguments: {' '.join(extra)}")  # with its own usage
    from g2p.artifacts.parquet import CorruptArtifactError
    from g2p.config import ConfigError

    try:
        return _run(args)
    except (ConfigError, CorruptArtifactError) as exc:  # a bad value or a damaged file: say which, no traceback
        print(f"g2p {args.command}: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader stopped early (`g2p compare F | head`): no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # Python's recipe: nothing left to flush
        return 1


def _run(args: argparse.Namespace) -> int:
    if args.command == "demo":
        from g2p.demo import run_demo

        run_demo(args.overrides)
    elif args.command == "bench":
        from g2p.bench import run_bench

        run_bench(args.overrides)
    elif args.command == "record":
        from g2p.record.cli import record_command

        return record_command(args)
    elif args.command == "compare":
        from g2p.analysis.external import check_unit, compare_config, compare_file, format_comparison

        check_unit(args.unit)  # before composing the config
        cfg = compare_config(args.overrides, args.pair)
        print(format_comparison(compare_file(args.file, cfg, args.unit), cfg, args.unit))
    elif args.command == "view":
        from g2p.record.cli import view_command

        return view_command(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
