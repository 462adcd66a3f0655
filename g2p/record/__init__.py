"""Rerun recordings rebuilt after the fact from the pipeline's Parquet logs.

`record_run` draws one trial (the leg posed from its logged angles, open and closed loop side
by side, plus its signals; a learning study's trial across its refinements), `record_summary`
one experiment's error per trial or per refinement, `record_babbling` a learner's motor babbling
and `record_training` the main maps' training; each returns the `.rrd` path. `g2p record` and `g2p view` (g2p/record/cli.py) wrap
them, and the pipeline's record rules write the default set from conf/record/default.yaml.
"""

from g2p.record.run import record_run
from g2p.record.settings import RecordError, run_path, sample_set, summary_path
from g2p.record.stages import record_babbling, record_training
from g2p.record.summary import record_summary

__all__ = ["RecordError", "record_babbling", "record_run", "record_summary", "record_training", "run_path",
           "sample_set", "summary_path"]
