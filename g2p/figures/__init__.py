"""The paper's figures, drawn from the metrics and raw frame logs alone.

One function per figure (g2p.figures.evaluation, .posture, .refinement), each taking
tables that follow g2p.artifacts.schema, a Style from conf/figures, and the output paths;
g2p.figures.render.plot reads a rule's files and dispatches by figure name.
"""

from g2p.figures.common import FigureError, Row, Style, save
from g2p.figures.evaluation import across_tasks, error_vs_delay, error_vs_period, pi_sensitivity, sample_run
from g2p.figures.population import learners
from g2p.figures.posture import collapse_verdicts, posture_under_weight
from g2p.figures.refinement import babbling_duration, last_refinement_box, refinement_curves
from g2p.figures.render import FIGURES, plot

__all__ = [
    "FIGURES",
    "FigureError",
    "Row",
    "Style",
    "across_tasks",
    "babbling_duration",
    "collapse_verdicts",
    "error_vs_delay",
    "error_vs_period",
    "last_refinement_box",
    "learners",
    "pi_sensitivity",
    "plot",
    "posture_under_weight",
    "refinement_curves",
    "sample_run",
    "save",
]
