# Appearance and content of the figures (g2p.figures). Sizes are inches. Loop, row and published
# colours come from the one palette (conf/palette); `colors` below holds only what it lacks.
# Which trial a sample run shows is each experiment's `sample_trial`, of learner `sample_learner`.
dpi: 150
font_size: 8
line_width: 1.2
marker_size: 4
sd_alpha: 0.2            # opacity of the mean ± sd band of the refinement curves
thin_alpha: 0.35         # opacity of the thin per-learner lines and dots beside a mean
sample_learner: 0        # the learner whose sample trial the sample-run figures draw
# The refinement, babbling-duration, delay and PI-gain figures mark each run whose commanded velocity
# lay outside the range its map was fitted on (metric `outside_training`) on more than this fraction
# of the run's steps: there the map extrapolates.
extrapolation_mark: 0.05
sizes:
  sample_run: [7.0, 4.0]         # two angle panels (one more per chassis panel, see height_per_panel)
  height_per_panel: 1.6          # extra height for each chassis panel of a sample run / posture
  error_vs_period: [5.5, 3.5]
  across_tasks: [7.0, 3.5]
  error_vs_condition: [5.5, 3.5]
  refinement_curves: [6.0, 3.8]
  babbling_duration_panel: [3.0, 3.2]   # one panel per (controller, map) row, side by side
  last_refinement_box: [5.5, 3.5]
  learners: [7.5, 3.8]
colors:
  collapse: "#7f7f7f"    # standing height and collapse threshold of the posture figure
  median: black          # box-plot medians (the boxes take their row's colour)
  babbling_cmap: viridis # one colour per babbling duration, sampled from this colormap
labels:
  open: open loop
  closed: closed loop
  desired: desired
# The experiment each single-experiment figure draws (conf/experiment names).
experiments:
  error_vs_period: cycle_period
  error_vs_delay: delay
  pi_sensitivity: pi_sensitivity
  posture: posture
  babbling_duration: babbling_duration
# The paper figure a single-experiment figure reproduces (its title names it).
paper_figures:
  error_vs_period: 6
  error_vs_delay: 10
# (controller, map) rows of the refinement experiments; colours from the palette (paper fig. 9).
rows:
  - {controller: open, map: ol_map, label: "OL, OL-trained map"}
  - {controller: closed, map: cl_map, label: "CL, CL-trained map"}
  - {controller: open, map: cl_map, label: "OL, CL-trained map"}
  - {controller: closed, map: ol_map, label: "CL, OL-trained map"}
# Sample runs (desired vs open vs closed angles): the experiment -> the paper figure it
# reproduces and which chassis signals get a panel of their own.
sample_runs:
  cyclical: {paper_figure: 4, chassis: []}
  point_to_point: {paper_figure: 5, chassis: []}
  cycle_period: {paper_figure: 7, chassis: []}
  gantry: {paper_figure: 8, chassis: [chassis_x]}
# Paper fig. 3: one bar group per experiment (short tick labels), then the refinement group:
# the last refinement of `refinement.experiment`, one bar per controller with its own map.
across_tasks:
  experiments:           # bar groups in this order: [experiment, tick label]
    - [cyclical, cyclical]
    - [cyclical_exact_inertia, "cyclical\n(exact inertia)"]
    - [point_to_point, point-to-point]
    - [cycle_period, cycle period]
    - [gantry, gantry]
  refinement:
    experiment: switched_maps
    label: "switched maps,\nlast refinement"   # the tick label of the refinement group
    rows: {open: ol_map, closed: cl_map}
  show_physical: true    # published physical-system bars beside the simulation bars
  show_published_simulation: true
# Mean ± sd error per refinement, one line per row (paper fig. 9 is switched_maps).
refinement_curves: [refine_same_task, refine_new_task, switched_maps]
# Box plots of the last refinement, one box per row; for the statistics experiment
# (stats.experiment) the rows of each stats.pairs entry side by side, with this test's p-value.
last_refinement_box: [refine_same_task, refine_new_task, switched_maps]
p_value_test: anova_f_oneway   # one of stats.tests (the paper's test)
babbling_duration:
  error_bars: 5          # refinements (evenly spread) that get mean ± sd error bars
  offset: 0.15           # refinements between the error bars of neighbouring durations
pi_sensitivity:
  log_y: false
# The population of learners (main_map.learners): per experiment, each learner's mean OL and CL
# error over the tasks, paired by a line, the population mean with its interval, the published
# simulation mean marked. Experiments in this order: [experiment, tick label].
learners:
  experiments:
    - [cyclical, cyclical]
    - [cyclical_exact_inertia, "cyclical\n(exact inertia)"]
    - [point_to_point, point-to-point]
    - [cycle_period, cycle period]
    - [gantry, gantry]
  # The population mean's interval (crossed learners x tasks bootstrap) is the tables' own: the
  # coverage, resamples and seed of report.bootstrap, the per-group generator of summary.md.
