"""`g2p bench` at a tiny size: every measurement it promises is printed, each against its
baseline, and nothing else of the jobs it times leaks into its output."""

from __future__ import annotations

import math
import re

from g2p.cli import main

TINY = ["bench.trials=2", "bench.babbling_duration=12", "bench.train_samples=2000", "bench.train_maps=[1,3]",
        "bench.train_epochs=1", "bench.repeats=1"]


def test_bench_prints_each_ratio_and_no_job_log_lines(capsys, in_tmp_dir):
    assert main(["bench", *TINY]) == 0
    out = capsys.readouterr().out
    assert "[rollout]" not in out, out  # the evaluate job's log line for the report, not a bench line
    ratio = re.search(r"ratio lockstep / rollout: ([0-9.]+)", out)
    assert ratio and float(ratio.group(1)) > 0, out
    for k in (1, 3):
        for kern in ("fused", "torch"):  # the configured kernel and the other, side by side
            m = re.search(rf"training K=\s*{k} maps x 2000 samples, 1 epochs, kernel {kern}: .* ([0-9.]+) GFLOP/s "
                          rf"\(([0-9]+)% of the baseline mm\)", out)
            assert m and float(m.group(1)) > 0, out
        speed = re.search(rf"training K=\s*{k}: kernel fused ([0-9.]+) x the speed of kernel torch \(the config's map.kernel: torch\)",
                          out)
        assert speed and float(speed.group(1)) > 0, out
    ev = re.search(r"evaluate cyclical, 2 trials \(([0-9]+) steps, log written\): ([0-9.]+) us per step end to end, "
                   r"([0-9.]+) x rollout", out)
    assert ev and int(ev.group(1)) > 0 and math.isfinite(float(ev.group(3))), out


def test_bench_without_a_compiler_benches_the_torch_kernel_and_says_why_not_fused(capsys, in_tmp_dir, monkeypatch):
    from g2p import kernel

    monkeypatch.setenv(kernel.CC_ENV, "no-such-cc-g2p")
    kernel.load.cache_clear()
    try:
        assert main(["bench", *TINY]) == 0
    finally:
        kernel.load.cache_clear()
    out = capsys.readouterr().out
    assert "training: kernel fused not benched: map.kernel: 'fused' compiles epoch.c with a C compiler" in out, out
    assert re.search(r"training K=\s*3 maps x 2000 samples, 1 epochs, kernel torch: .* GFLOP/s", out), out
    assert "kernel fused:" not in out and "x the speed of kernel torch" not in out, out


def test_a_bench_task_without_its_experiment_is_refused_before_any_benchmark(capsys):
    assert main(["bench", "~experiment.cyclical"]) == 2
    out = capsys.readouterr()
    assert "config key bench.task: 'cyclical' must also name an experiment" in out.err and "lockstep" not in out.out
