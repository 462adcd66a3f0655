"""Rerun recordings rebuilt after the fact from the pipeline's Parquet logs.

`record_run` draws one trial (the leg posed from its logged angles, open and closed loop side
by side, plus its signals; a learning study's trial across its refinements), `record_summary`
one experiment's error per trial or per refinement, `record_babbling` a learner's motor babbling
and `record_training` the main maps' training; each returns the `.rrd` path. `g2p record` and `g2p view` (g2p/record/cli.py) wrap
them, and the pipeline's record rules write the default set from conf/record/default.yaml.
"""

import importlib

# Imported on first use (PEP 562): the workflow's parse reads only g2p.record.settings, and the
# recorders pull in rerun.
_WHERE = {"record_run": "run", "RecordError": "settings", "run_path": "settings", "sample_set": "settings",
          "summary_path": "settings", "record_babbling": "stages", "record_training": "stages",
          "record_summary": "summary"}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name in _WHERE:
        return getattr(importlib.import_module(f"g2p.record.{_WHERE[name]}"), name)
    raise AttributeError(f"module 'g2p.record' has no attribute {name!r}")
