"""The `g2p` command: demo, bench, compare, record and view (the pipeline itself runs with `snakemake`)."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="g2p", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("demo", help="babble, train a map, run random cyclical tasks open- and closed-loop")
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. seed=3 demo.tasks=10")

    p = sub.add_parser("bench", help="physics and training throughput against mujoco.rollout")
    p.add_argument("overrides", nargs="*", help="Hydra overrides")

    p = sub.add_parser("record", help="rebuild a Rerun recording (.rrd) of a run from the Parquet logs")
    p.add_argument("experiment")
    p.add_argument("--trial", type=int, default=0)
    p.add_argument("--learner", type=int, default=None,
                   help="evaluation experiments: which learner's map (default record.sample.learner)")
    p.add_argument("--refinement", type=int, default=None)
    p.add_argument("--data", default="data", help="pipeline data folder")
    p.add_argument("--out", default=None, help="output .rrd path")

    p = sub.add_parser("compare", help="the paper's statistics (ANOVA, Wilcoxon, paired t) on per-trial errors "
                                       "from a CSV or Parquet file: long (columns trial, controller, map, "
                                       "error) or wide (a column per input, e.g. closed/cl_map), optionally "
                                       "with a refinement column")
    p.add_argument("file")
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. stats.n_boot=2000")

    p = sub.add_parser("view", help="open a recording (or record a run first) in the Rerun viewer")
    p.add_argument("target", help="an .rrd file, or EXPERIMENT[/TRIAL] to record first")
    p.add_argument("--data", default="data")

    args = parser.parse_args(argv)
    from g2p.artifacts.parquet import CorruptArtifactError
    from g2p.config import ConfigError

    try:
        return _run(args)
    except (ConfigError, CorruptArtifactError) as exc:  # a bad value or a damaged file: say which, no traceback
        print(f"g2p {args.command}: {exc}", file=sys.stderr)
        return 2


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
        from g2p.analysis.external import compare_config, compare_file, format_comparison

        cfg = compare_config(args.overrides)
        print(format_comparison(compare_file(args.file, cfg), cfg))
    elif args.command == "view":
        from g2p.record.cli import view_command

        return view_command(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
