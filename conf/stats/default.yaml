# Paired statistics on experiment 10, switched maps (shared/spec/experiments.md, "Statistics").
# Each pair compares two (controller, map) inputs on the same tasks, matched by trial index.
experiment: switched_maps    # metrics table read: data/metrics/<experiment>.parquet
metric: error                # metrics column compared (rad)
alpha: 0.05                  # significance level the report marks
ci_level: 0.95               # confidence level of the bootstrap interval of the mean difference
n_boot: 10000                # bootstrap resamples per pair and refinement (scipy.stats.bootstrap, percentile)
bootstrap_seed: ${seed}      # one generator per (pair, refinement) is derived from it
bootstrap_max_values: 20000000  # resampled values one bootstrap holds at once (8 bytes each: 160 MB); a bigger one runs in batches
tests: [anova_f_oneway, wilcoxon_signed_rank, paired_t]
wilcoxon:
  zero_method: wilcox        # scipy.stats.wilcoxon: wilcox | pratt | zsplit
  method: auto               # scipy.stats.wilcoxon: auto | exact | asymptotic
# Words the report uses for each input; also the controllers and maps a pair may name.
labels:
  controller: {open: open loop, closed: closed loop}
  map: {ol_map: OL map, cl_map: CL map}
# published_anova_p: the authors' stored results (scipy f_oneway on the last refinement). The
# paper's text attaches them the other way round (shared/spec/experiments.md, "The statistics the paper
# reports"); report.claims.cl_map_better.paper_text_p keeps the text's attribution.
pairs:
  - id: closed_loop_cl_map_vs_ol_map
    a: {controller: closed, map: cl_map}
    b: {controller: closed, map: ol_map}
    published_anova_p: 1.0234e-07
  - id: open_loop_ol_map_vs_cl_map
    a: {controller: open, map: ol_map}
    b: {controller: open, map: cl_map}
    published_anova_p: 3.0927e-04
