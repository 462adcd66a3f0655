"""Analysis of run logs: per-run metrics, statistics."""
