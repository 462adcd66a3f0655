"""The reproduction report: each claim of the paper checked against this run's data.

`write_report(cfg, root, out)` writes reports/report.md: a claims table (the paper's words and
published numbers, this simulation's value with an interval, a verdict computed from the
metrics with the thresholds of conf/report/claims.yaml, the evidence and the figure), the
side-by-side tables against the published simulation and physical-system numbers, and the
provenance (config hash, package versions, git revision, per-stage wall time and physics
steps). `g2p.report.robustness` repeats the claims over several root seeds.
"""

from g2p.report.build import ClaimResult, evaluate_claims, render_report, write_report
from g2p.report.checks import Check, verdict
from g2p.report.claims import REGISTRY, Outcome, register
from g2p.report.settings import load_settings

__all__ = ["REGISTRY", "Check", "ClaimResult", "Outcome", "evaluate_claims", "load_settings", "register",
           "render_report", "verdict", "write_report"]
