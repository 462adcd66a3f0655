# Appearance and content of the figures (g2p.figures). Sizes are inches; colours are any
# matplotlib colour. Which trial a sample run shows is each experiment's `sample_trial`.
dpi: 150
font_size: 8
line_width: 1.2
marker_size: 4
sd_alpha: 0.2            # opacity of the mean ± sd band of the refinement curves
sizes:
  sample_run: [7.0, 4.0]         # two angle panels (one more per chassis panel, see height_per_panel)
  height_per_panel: 1.6          # extra height for each chassis panel of a sample run / posture
  error_vs_period: [5.5, 3.5]
  across_tasks: [7.0, 3.5]
  error_vs_condition: [5.5, 3.5]
  refinement_curves: [6.0, 3.8]
  babbling_duration_panel: [3.0, 3.2]   # one panel per (controller, map) row, side by side
  last_refinement_box: [5.5, 3.5]
colors:
  desired: black
  open: "#1f77b4"        # paper: open loop blue
  closed: "#ff7f0e"      # paper: closed loop orange
  open_reference: "#d62728"   # paper fig. 10: the open-loop reference in red
  collapse: "#7f7f7f"
  median: black          # box-plot medians (the boxes take their row's colour)
  babbling_cmap: viridis # one colour per babbling duration, sampled from this colormap
labels:
  open: open loop
  closed: closed loop
  desired: desired
# The experiment each single-experiment figure draws (conf/experiment names).
experiments:
  error_vs_period: cycle_period     # paper fig. 6
  error_vs_delay: delay             # paper fig. 10
  pi_sensitivity: pi_sensitivity
  posture: posture
  babbling_duration: babbling_duration
# (controller, map) rows of the refinement experiments; colours follow paper fig. 9.
rows:
  - {controller: open, map: ol_map, label: "OL, OL-trained map", color: "#1f77b4"}
  - {controller: closed, map: cl_map, label: "CL, CL-trained map", color: "#ff7f0e"}
  - {controller: open, map: cl_map, label: "OL, CL-trained map", color: "#2ca02c"}
  - {controller: closed, map: ol_map, label: "CL, OL-trained map", color: "#d62728"}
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
    - [point_to_point, point-to-point]
    - [cycle_period, cycle period]
    - [gantry, gantry]
  refinement:
    experiment: switched_maps
    label: refinement (last)
    rows: {open: ol_map, closed: cl_map}
  show_physical: true    # published physical-system bars beside the simulation bars
  show_published_simulation: true
# Mean ± sd error per refinement, one line per row (paper fig. 9 is switched_maps).
refinement_curves: [refine_same_task, refine_new_task, switched_maps]
# Box plots of the last refinement, one box per row.
last_refinement_box: [refine_same_task, refine_new_task, switched_maps]
pi_sensitivity:
  log_y: false
