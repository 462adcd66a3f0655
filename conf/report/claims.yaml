# The reproduction report (g2p.report -> reports/report.md). Each entry of `claims` is one claim
# of the paper's Results, checked by the function of the same id in g2p/report/claims.py, shown
# in the row order of `order`. Adding a claim = one registered function + one entry (+ its id in `order`).
#
# A claim is a list of checks, each an estimate with a bootstrap confidence interval against a
# threshold below. Estimates are population estimates: where every learner (map) ran the same
# tasks (evaluation experiments) the interval is the crossed learners × tasks bootstrap; where
# each task has its own learner (refinement experiments) it is one level over learners. A check passes when its whole interval is on the claimed side of the
# threshold, is "point only" when just the estimate is, and fails otherwise; a check whose runs
# include diverged ones (counted, never averaged) cannot pass outright. A claim holds when every
# check passes, does not hold when every check fails, and holds partly in between.
# `paper` quotes the paper's words; the thresholds are those words' numbers with the tolerance
# stated beside them (the published numbers are read off plots).
bootstrap:
  n_boot: 2000           # percentile-bootstrap resamples per interval (crossed or one-level)
  ci_level: 0.95         # also the central range of per-map means a published value is placed in
  seed: ${seed}          # each claim has its own generator, derived from this and the claim's id
  # A run smaller than the default with a sample (learners, or an experiment's tasks) of fewer units
  # than this is told at its top that its intervals understate the uncertainty (the default
  # study's smallest samples are 5 learners).
  small_sample: 5

# The table's rows, in this order (the config snapshot sorts mapping keys, so order is explicit).
order: [closed_beats_open, error_vs_period, gantry_contact, posture_collapse, learning_plateau, cl_map_better,
        delay_robust, pi_sensitivity, same_task_improves, new_task_generalizes, short_babbling_suffices]

claims:
  closed_beats_open:
    title: Closed loop beats open loop on every task
    paper: "we see the close-loop control architecture reduces the error compared to the open-loop one in all cases"
    figures: [across_tasks]
    experiments: [cyclical, point_to_point, cycle_period, gantry]   # the tasks of the paper's fig. 3
    margin: 0.0          # rad; the mean paired difference OL - CL must exceed it on every task

  error_vs_period:
    title: Error against cycle period
    paper: "improved performance of the close-loop system for cycle period durations longer than ~2 seconds [...] the open-loop system also has problems at short cycle periods [...] but the error does not improve as the cycle periods lengthen. The close-loop system plateaus at a small average error of 0.1-0.2 rads per cycle quickly and then continues to reduce slowly. The error in the open-loop system, in contrast, has an error that is roughly twice as large with minimum at periods of ~1.5-2 seconds"
    figures: [error_vs_period, sample_run_cycle_period]
    experiment: cycle_period
    beyond_period: 2.0   # s; "longer than ~2 seconds" splits the trials into short and long periods
    plateau_band: [0.05, 0.25]   # rad; the paper's 0.1-0.2 widened by 0.05 either side
    ratio_band: [1.5, 3.0]       # OL / CL mean error beyond beyond_period: "roughly twice as large"
    ol_min_band: [1.0, 2.5]      # s; the paper's ~1.5-2 s widened by 0.5 s either side
    smooth_trials: 3     # running median over this many neighbouring periods before locating the OL minimum
    # Beyond beyond_period the fitted change of each loop's error across the periods (least-squares
    # slope against the period × the periods' span): CL's must be below 0 ("continues to reduce
    # slowly"), OL's at least -ol_flat_tolerance ("does not improve": a fall within it is none).
    ol_flat_tolerance: 0.01   # rad; the refinement claims' late_rise_max, the same "no change" tolerance

  gantry_contact:
    title: Heavy contact on the gantry
    paper: "the open-loop system failed to clear the ground and could not complete the movement cycle [...] the close-loop system was able to complete the swing-phase and recover from the ground contact [...] very small errors"
    figures: [sample_run_gantry, across_tasks]
    experiment: gantry
    fail_ratio: 2.0      # OL mean error at least this multiple of CL's: OL "could not complete the movement cycle"
    travel_ratio: 0.5    # OL mean |forward travel| at most this share of CL's: a leg that cannot clear the ground does not push the chassis along
    recover_error: 0.2   # rad; CL mean error at most this ("very small"; the upper end of the in-air plateau)

  posture_collapse:
    title: Holding a posture under a weight
    paper: "the open-loop system cannot compensate when a weight is applied to the chassis of the leg (the leg collapses under the weight). In contrast, the close-loop system [...] maintains the prescribed posture"
    figures: [posture]
    experiment: posture  # collapse threshold: that experiment's collapse_drop (m below the standing height)
    hold_error: 0.2      # rad; CL angle RMSE over hold_window at most this: the posture is held

  learning_plateau:
    title: Feedback accelerates learning
    paper: "Both systems exhibit the expected reduction of error with increasing experience. However, this trend is accelerated in the close-loop system where both the mean and the standard deviation of the error plateau after only ~6 refinements"
    figures: [refinement_switched_maps]
    experiment: switched_maps   # paper fig. 9
    open_row: [open, ol_map]
    closed_row: [closed, cl_map]
    # A curve has plateaued from the first refinement after which it stays within
    # max(plateau_fraction * (its range), plateau_abs) of its value at the last refinement. The
    # paper says both the mean and the sd plateau: the CL mean curve and the CL sd curve (across
    # learners) are each checked with this rule against plateau_by.
    plateau_fraction: 0.1
    plateau_abs: 0.005   # rad
    plateau_by: 8        # refinement; the paper's ~6 plus 2

  cl_map_better:
    title: A map refined on closed-loop data is better under either controller
    paper: "Open-loop system shows accelerated learning and smaller error when using the inverse map trained by the close-loop data [...] the close-loop system [...] has smaller mean and standard deviation with the inverse map trained with data collected by the close-loop system. The p-value between the 50 trials of the last refinement of close-loop systems using close-loop and open-loop inverse maps [...] was 3.0927e-04. This measure for the open-loop systems [...] was 1.0234e-07"
    figures: [last_refinement_switched_maps, refinement_switched_maps]
    # The pairs, the significance level and the published p-values are conf/stats (stats.pairs, stats.alpha).
    test: anova_f_oneway # the stats table's test whose p-value decides (the paper's)
    cl_map: cl_map       # the map refined on closed-loop runs
    # The pairs of these controllers also check the spread across tasks at the last refinement
    # (sd with the other map − with the cl_map > 0): the paper says so of the closed loop only.
    sd_controllers: [closed]
    # The p-value the paper's text attaches to each pair (stats.pairs ids). The authors' stored
    # results (stats.pairs[].published_anova_p) give them the other way round; the report says so.
    paper_text_p: {closed_loop_cl_map_vs_ol_map: 3.0927e-04, open_loop_ol_map_vs_cl_map: 1.0234e-07}

  delay_robust:
    title: Closed loop beats open loop for feedback delays up to 100 ms
    paper: "the close-loop system outperforms it for delays up to 100 ms"
    figures: [error_vs_delay]
    experiment: delay
    max_delay: 0.1       # s; the delays the claim covers
    margin: 0.0          # rad; mean paired OL - CL must exceed it at every such delay

  pi_sensitivity:
    title: Performance stays satisfactory over a wide range of PI gains
    paper: "we briefly explored the sensitivity to a wide range of PI gains over 50 cyclical movements and found that it still yields satisfactory performance"
    figures: [pi_sensitivity]
    experiment: pi_sensitivity
    exponent_range: [-6, 6]   # gains (P, I) * 2^k for k in this range are covered
    satisfactory_ratio: 0.5   # CL mean error at most this share of OL's on the same tasks is "satisfactory"

  same_task_improves:
    title: Learning on the same task keeps reducing the error
    paper: "an efficient system should be able to start performing as soon as possible and improving the performance with the data coming from each experience [...] Both systems exhibit the expected reduction of error with increasing experience"
    figures: [refinement_refine_same_task, last_refinement_refine_same_task]
    experiment: refine_same_task
    rows: [[open, ol_map], [closed, cl_map], [open, cl_map]]   # every row the experiment runs
    margin: 0.0          # rad; mean paired error at the first refinement − at the last must exceed it, per row
    late_rise_max: 0.01  # rad; and the fitted rise over the late refinements (slope × span) at most this
    late_window: 0.5     # the late refinements: this last fraction of them (0.5: the last half, the middle one too when odd)

  new_task_generalizes:
    title: Refining on new tasks back to back still reduces the error (no over-fitting)
    paper: "we also tested refinements for both systems for 50 random cyclical movements introduced back to back and saw similar descending trend in the error even for the movement cycles that were not experienced before"
    figures: [refinement_refine_new_task, last_refinement_refine_new_task]
    experiment: refine_new_task
    rows: [[open, ol_map], [closed, cl_map], [open, cl_map]]
    # Per row: the least-squares slope of error over refinements (mean over learners) below 0, and
    # the fitted rise over the late refinements (slope × span) at most this (rad).
    late_rise_max: 0.01
    late_window: 0.5     # the late refinements: this last fraction of them, as for same_task_improves

  short_babbling_suffices:
    title: Feedback performs well after only 60 s of babbling
    paper: "feedback accelerates learning and enhances G2P's continual refinement of the initial inverse map by providing the system with more relevant data to train on. This allows the system to perform well even after only 60 seconds of initial motor babbling"
    figures: [babbling_duration]
    experiment: babbling_duration
    row: [closed, cl_map]
    short_babbling: 60.0   # s; the paper's "only 60 seconds"
    long_babbling: 300.0   # s; the main map's 5 minutes
    max_error: 0.1         # rad; CL mean error at the last refinement after short babbling at most this ("perform well")
    margin: 0.02           # rad; and at most this much above the error after long babbling

# Published simulation numbers the paper states only as plots (rad, approximate); the physical
# system's numbers are conf/reference/published.yaml, the published p-values conf/stats.
published_simulation:
  switched_maps:        # paper fig. 9: mean error at the first and the last refinement
    open: {row: [open, ol_map], first: 0.49, last: 0.15}
    closed: {row: [closed, cl_map], first: 0.09, last: 0.03}

# Side-by-side tables of the report: these tasks' mean ± sd beside the published values.
side_by_side:
  tasks: [cyclical, point_to_point, cycle_period, gantry]
  cycle_period: cycle_period   # the experiment compared with the physical error-vs-period curve

# `snakemake robustness`: the study repeated per seed (babbling and tasks), each in its own
# directory data/robustness/seed_<s>, then every claim restated across seeds.
robustness:
  seeds: [2019, 2020, 2021]
  ci_level: 0.95         # Student-t interval of the across-seed mean of each claim's value
