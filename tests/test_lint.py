"""`snakemake --lint` is clean but for the per-rule environment lint: the project runs every rule
in one Python environment (pyproject.toml), so no rule names a conda env or container."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ALLOWED = {"Specify a conda environment or container for each rule."}


def test_snakemake_lint_has_only_the_environment_lint(tmp_path):
    res = subprocess.run([sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(tmp_path),
                          "--lint", "--config", f"overrides={json.dumps(['preset=quick'])}"],
                         capture_output=True, text=True, timeout=600)
    out = res.stdout + res.stderr
    lints = re.findall(r"^\s+\* (.+?):?$", out, flags=re.M)
    assert lints, out[-2000:]  # the environment lint is always there: the linter ran
    assert set(lints) <= ALLOWED, sorted(set(lints) - ALLOWED)
