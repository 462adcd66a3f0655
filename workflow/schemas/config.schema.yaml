$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  The resolved g2p configuration (composed from conf/ by g2p.config), closed at every level: an
  unknown key is an error wherever it is and whatever its `+` prefix. Every `number` is finite
  (g2p.validate refuses NaN and infinities). g2p.validate adds the checks a schema cannot
  express: registered tasks and their signatures, plant variants, run lengths against delays,
  desired angles against the joint ranges, the experiments other sections name, sampleable cycle
  periods, and each section's own settings (report, stats, record).
  A new key is one entry here (and its value in conf/).
type: object
additionalProperties: false
required: [seed, task_modules, pipeline, resources, numerics, main_map, plant, babbling, map, controller, refinement, task, experiment]
$defs:
  positive: {type: number, exclusiveMinimum: 0}
  nonnegative: {type: number, minimum: 0}
  fraction: {type: number, minimum: 0, maximum: 1}
  level: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: "a probability strictly between 0 and 1"}
  count: {type: integer, minimum: 1}
  index: {type: integer, minimum: 0}
  name: {type: string, minLength: 1}
  names: {type: array, items: {$ref: "#/$defs/name"}}
  hex: {type: string, pattern: "^#[0-9a-fA-F]{6}$", description: "#rrggbb sRGB colour"}
  colour: {type: string, minLength: 1, description: "any matplotlib colour"}
  rgb: {type: array, items: {type: integer, minimum: 0, maximum: 255}, minItems: 3, maxItems: 4, description: "RGB(A) 0..255"}
  rgba: {type: array, items: {type: integer, minimum: 0, maximum: 255}, minItems: 4, maxItems: 4}
  size: {type: array, items: {$ref: "#/$defs/positive"}, minItems: 2, maxItems: 2, description: "width, height in inches"}
  joint_pair: {type: array, items: {type: number}, minItems: 2, maxItems: 2, description: "(hip, knee)"}
  gain_pair: {type: array, items: {$ref: "#/$defs/nonnegative"}, minItems: 2, maxItems: 2,
              description: "(hip, knee), >= 0 (a negative gain would be positive feedback)"}
  amplitude: {type: number, minimum: 0, maximum: 3.141592653589793, description: "rad, 0..pi (at most a half turn)"}
  # Seeds and seed keys are numpy SeedSequence words: 0 .. 2**32 - 1.
  seed_word: {type: integer, minimum: 0, maximum: 4294967295}
  range: {type: array, items: {type: number}, minItems: 2, maxItems: 2, description: "[low, high]"}
  n_boot: {type: integer, maximum: 100000, description: "bootstrap resamples (each holds every resampled unit: memory grows with it); at least 2 / (1 - ci_level), checked beside the level (40 at 0.95)"}
  row: {type: array, prefixItems: [{enum: [open, closed]}, {enum: [ol_map, cl_map]}], minItems: 2, maxItems: 2,
        description: "(controller, map)"}
  vec3: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
  link_inertia: {enum: [published, exact], description: "link inertia: the published values or MuJoCo's exact ones"}
  megabytes: {type: number, exclusiveMinimum: 0, maximum: 1.0e+7, description: "MB (at most 10 TB)"}
  minutes: {type: number, exclusiveMinimum: 0, maximum: 1.0e+6, description: "minutes of wall time (at most about two years)"}
  job: {type: object, additionalProperties: false, required: [mem_mb, runtime],
        properties: {mem_mb: {$ref: "#/$defs/megabytes"}, runtime: {$ref: "#/$defs/minutes"}},
        description: "a job's request: mem_mb (MB) and runtime (minutes)"}
  learner_group_job: {type: object, additionalProperties: false, required: [mem_mb, runtime, mem_mb_per_learner, runtime_per_learner],
        properties: {mem_mb: {$ref: "#/$defs/megabytes"}, runtime: {$ref: "#/$defs/minutes"},
                     mem_mb_per_learner: {$ref: "#/$defs/megabytes"}, runtime_per_learner: {$ref: "#/$defs/minutes"}},
        description: "a group's request: mem_mb + mem_mb_per_learner x its learners (MB), runtime + runtime_per_learner x its learners (minutes)"}
  slide:
    oneOf:
      - {type: "null"}
      - type: object
        additionalProperties: false
        required: [frictionloss, damping, springdamper]
        properties:
          frictionloss: {$ref: "#/$defs/nonnegative"}
          damping: {$ref: "#/$defs/nonnegative"}
          springdamper: {type: array, items: {$ref: "#/$defs/nonnegative"}, minItems: 2, maxItems: 2}
  inertial:
    type: object
    additionalProperties: false
    required: [mass, ipos, iquat, inertia]
    properties:
      mass: {$ref: "#/$defs/positive", description: "kg"}
      ipos: {$ref: "#/$defs/vec3", description: "centre of mass in the body frame, m"}
      iquat: {type: array, items: {type: number}, minItems: 4, maxItems: 4, description: "principal axes (w, x, y, z)"}
      inertia: {type: array, items: {$ref: "#/$defs/positive"}, minItems: 3, maxItems: 3, description: "principal moments, kg m^2"}
  per_loop_fraction: {type: object, additionalProperties: false, properties: {open: {$ref: "#/$defs/fraction"}, closed: {$ref: "#/$defs/fraction"}}}
  per_loop_positive: {type: object, additionalProperties: false, properties: {open: {$ref: "#/$defs/positive"}, closed: {$ref: "#/$defs/positive"}}}
  sweep_values: {type: array, items: {type: number}, minItems: 1, uniqueItems: true, description: "each value once (0 and -0.0 are one value): a repeated value would give two runs the same keys"}
  per_experiment_number: {type: object, additionalProperties: {type: number}}
  claim:
    type: object
    required: [title, paper, figures]
    description: "one claim; its own parameters are checked by g2p.report.settings against the claim's function"
    properties:
      title: {$ref: "#/$defs/name"}
      paper: {$ref: "#/$defs/name"}
      figures: {$ref: "#/$defs/names"}
  cyclical_params:
    type: object
    properties:
      period: {$ref: "#/$defs/positive", description: "s, cycle period T"}
      cycles: {$ref: "#/$defs/count"}
      n_features: {type: integer, minimum: 3}
      features:
        oneOf:
          - {enum: [random, ones]}
          - {type: array, minItems: 3, items: {$ref: "#/$defs/fraction"}}
      hip_amplitude: {$ref: "#/$defs/amplitude"}
      knee_amplitude: {$ref: "#/$defs/amplitude"}
  point_to_point_params:
    type: object
    properties:
      n_targets: {$ref: "#/$defs/count"}
      hold: {$ref: "#/$defs/positive", description: "s per target"}
      hip_range: {$ref: "#/$defs/range"}
      knee_range: {$ref: "#/$defs/range"}
  posture_params:
    type: object
    properties:
      phases:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [duration, angles]
          properties:
            duration: {$ref: "#/$defs/positive", description: "s"}
            angles: {$ref: "#/$defs/joint_pair"}
properties:
  seed: {$ref: "#/$defs/seed_word", description: "root seed of every generator"}
  task_modules: {$ref: "#/$defs/names", description: "modules imported first; they register tasks"}
  pipeline:
    type: object
    additionalProperties: false
    required: [shard_size, refine_shard_size, shard_learners, maps_per_job, max_shard_steps, max_jobs, torch_threads,
               malloc_mmap_threshold, check_every, lockstep_group]
    properties:
      shard_size: {$ref: "#/$defs/count", description: "trials per evaluate job"}
      refine_shard_size: {$ref: "#/$defs/count", description: "trials per refine job"}
      shard_learners: {$ref: "#/$defs/count", description: "learners per evaluate job"}
      maps_per_job: {$ref: "#/$defs/count", description: "learners whose main maps one train_map job fits together"}
      max_shard_steps: {$ref: "#/$defs/count", description: "physics steps per evaluate job at most (bounds its memory), and per run"}
      max_jobs: {$ref: "#/$defs/count", description: "jobs the study may make at most"}
      torch_threads: {$ref: "#/$defs/count", description: "torch intra-op threads per job"}
      malloc_mmap_threshold: {type: integer, minimum: 0, maximum: 33554432,
                              description: "bytes from which every job's allocations are mapped (glibc's MALLOC_MMAP_THRESHOLD_, set in the jobs' environment); 0: the C library's default"}
      check_every: {$ref: "#/$defs/count", description: "steps between divergence checks"}
      lockstep_group: {$ref: "#/$defs/count", description: "closed-loop trials stepped in lockstep at most"}
  resources:
    type: object
    additionalProperties: false
    required: [calibrate, babble, train_map, evaluate, refine, compute_metrics, summary_table, statistics, plot_figure,
               record_run, record_summary, record_babbling, record_training, write_report, seed_claims,
               summarize_robustness, report_front_page]
    description: "what each rule's jobs ask their executor for (Snakemake's mem_mb and runtime); a request, not a parameter: changing it reruns no job"
    properties:
      calibrate: {$ref: "#/$defs/job"}
      babble: {$ref: "#/$defs/learner_group_job"}
      train_map: {$ref: "#/$defs/learner_group_job"}
      evaluate:
        type: object
        additionalProperties: false
        required: [mem_mb, mem_mb_per_million_steps, runtime]
        description: "an evaluate job's request: mem_mb + mem_mb_per_million_steps x its physics steps / 1e6 (MB), runtime (minutes)"
        properties:
          mem_mb: {$ref: "#/$defs/megabytes", description: "MB whatever the job's size (at most 10 TB)"}
          mem_mb_per_million_steps: {$ref: "#/$defs/megabytes", description: "MB per million physics steps of the job (at most 10 TB)"}
          runtime: {$ref: "#/$defs/minutes"}
      refine: {$ref: "#/$defs/job"}
      compute_metrics: {$ref: "#/$defs/job"}
      summary_table: {$ref: "#/$defs/job"}
      statistics: {$ref: "#/$defs/job"}
      plot_figure: {$ref: "#/$defs/job"}
      record_run: {$ref: "#/$defs/job"}
      record_summary: {$ref: "#/$defs/job"}
      record_babbling: {$ref: "#/$defs/job"}
      record_training: {$ref: "#/$defs/job"}
      write_report: {$ref: "#/$defs/job"}
      seed_claims: {$ref: "#/$defs/job"}
      summarize_robustness: {$ref: "#/$defs/job"}
      report_front_page: {$ref: "#/$defs/job"}
  numerics:
    type: object
    additionalProperties: false
    required: [isa]
    properties:
      isa: {enum: [x86-64-v3, native], description: "vector kernels of torch, MKL and numpy in every job: x86-64-v3 (AVX2 on any x86-64 CPU: the same bits on every machine) or native (each CPU its fastest)"}
  plant:
    type: object
    additionalProperties: false
    required: [timestep, solver_tolerance, variants, divergence_warnings, joint_range_margin]
    properties:
      timestep: {$ref: "#/$defs/positive", description: "physics step, s"}
      solver_tolerance: {type: number, exclusiveMinimum: 0, maximum: 0.01, description: "MuJoCo opt.tolerance; far above 1e-2 the compile's lengthrange computation fails or never ends"}
      joint_range_margin: {$ref: "#/$defs/nonnegative", description: "rad beyond the joint range before a run is invalid"}
      hinges:
        type: object
        additionalProperties: false
        properties:
          damping: {$ref: "#/$defs/nonnegative", description: "N m s/rad, both hinges' viscous damping"}
          frictionloss: {$ref: "#/$defs/nonnegative", description: "N m, both hinges' dry friction"}
      muscle_force: {$ref: "#/$defs/positive", description: "N, every muscle's peak isometric force"}
      link_inertia: {$ref: "#/$defs/link_inertia"}
      published_inertia:
        type: object
        additionalProperties: false
        required: [thigh, shank]
        properties:
          thigh: {$ref: "#/$defs/inertial"}
          shank: {$ref: "#/$defs/inertial"}
      divergence_warnings:
        type: array
        items: {type: string, pattern: "^mjWARN_[A-Z]+$"}
        description: "MuJoCo warnings that mark a run diverged"
      variants:
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          additionalProperties: false
          required: [chassis_z, chassis_mass, slide_x, slide_z]
          properties:
            chassis_z: {type: number, description: "m"}
            chassis_mass: {$ref: "#/$defs/positive", description: "kg"}
            slide_x: {$ref: "#/$defs/slide"}
            slide_z: {$ref: "#/$defs/slide"}
  babbling:
    type: object
    additionalProperties: false
    required: [duration, switch_probability, initial_level, drop_samples, plant]
    properties:
      duration: {$ref: "#/$defs/positive", description: "s of babbling"}
      switch_probability: {type: number, exclusiveMinimum: 0, maximum: 1,
                           description: "a probability per step and muscle in (0, 1]: 0 would hold initial_level for the whole babbling, no motion to learn from"}
      initial_level: {$ref: "#/$defs/fraction", description: "activation before the first switch"}
      drop_samples: {$ref: "#/$defs/index"}
      plant: {$ref: "#/$defs/name"}
  main_map:
    type: object
    additionalProperties: false
    required: [babbling_duration]
    properties:
      babbling_duration: {$ref: "#/$defs/positive", description: "s of babbling of the evaluation maps"}
      learners: {$ref: "#/$defs/count", description: "learners (own babbling and map) per evaluation"}
      seed_key: {$ref: "#/$defs/seed_word", description: "first babbling/map seed key (with the learners: below 2**32)"}
  map:
    type: object
    additionalProperties: false
    required: [hidden, activation, learning_rate, batch_size, alpha, max_epochs, tol, n_iter_no_change, beta1, beta2,
               epsilon, standardize, dtype, kernel]
    properties:
      hidden: {type: integer, minimum: 1, maximum: 4096, description: "hidden units (at most 4096: a batched fit's buffers grow with it)"}
      activation: {enum: [logistic]}
      learning_rate: {$ref: "#/$defs/positive"}
      batch_size: {$ref: "#/$defs/count"}
      alpha: {$ref: "#/$defs/nonnegative"}
      max_epochs: {$ref: "#/$defs/count"}
      tol: {$ref: "#/$defs/nonnegative"}
      n_iter_no_change: {$ref: "#/$defs/count"}
      beta1: {type: number, minimum: 0, exclusiveMaximum: 1}
      beta2: {type: number, minimum: 0, exclusiveMaximum: 1}
      epsilon: {$ref: "#/$defs/positive"}
      standardize: {type: boolean}
      dtype: {enum: [float32, float64]}
      kernel: {enum: [fused, torch], description: "fused: the C kernel g2p/kernel/epoch.c (needs a C compiler); torch: batched torch steps"}
  controller:
    type: object
    additionalProperties: false
    required: [P, I, delay]
    properties:
      P: {$ref: "#/$defs/gain_pair", description: "proportional gains (hip, knee)"}
      I: {$ref: "#/$defs/gain_pair", description: "integral gains (hip, knee)"}
      delay: {$ref: "#/$defs/index", description: "sensory delay, physics steps"}
  refinement:
    type: object
    additionalProperties: false
    required: [drop_fraction, warm_start]
    properties:
      drop_fraction: {type: number, minimum: 0, exclusiveMaximum: 1, description: "share of each run dropped before it is learned from"}
      warm_start: {type: boolean}
  task:
    type: object
    description: "defaults of each registered task (conf/task/<name>.yaml), checked against its function's signature"
    properties:
      cyclical: {$ref: "#/$defs/cyclical_params"}
      point_to_point: {$ref: "#/$defs/point_to_point_params"}
      posture: {$ref: "#/$defs/posture_params"}
    additionalProperties: {type: object}
  experiment:
    type: object
    minProperties: 1
    additionalProperties:
      type: object
      additionalProperties: false
      required: [number, title, kind, plant, trials, task, task_params, trial_sweep, closed_sweep, sample_trial]
      properties:
        number: {type: integer, minimum: 1}
        title: {$ref: "#/$defs/name"}
        kind: {enum: [evaluation, refinement]}
        plant: {$ref: "#/$defs/name"}
        trials: {$ref: "#/$defs/count", description: "tasks (trials) in the experiment"}
        task: {$ref: "#/$defs/name"}
        task_params: {type: object, description: "overrides of the task's defaults"}
        task_stream: {type: [string, "null"], description: "name of a shared stream of tasks"}
        link_inertia: {oneOf: [{type: "null"}, {$ref: "#/$defs/link_inertia"}]}
        trial_sweep:
          oneOf:
            - {type: "null"}
            - type: object
              additionalProperties: false
              required: [param, start, stop]
              description: "trial i runs with param = linspace(start, stop, trials)[i]"
              properties:
                param: {$ref: "#/$defs/name"}
                start: {type: number}
                stop: {type: number}
        closed_sweep:
          oneOf:
            - {type: "null"}
            - type: object
              additionalProperties: false
              required: [param, values]
              properties:
                param: {enum: [delay, gain_exponent]}
                values: {$ref: "#/$defs/sweep_values"}
              if: {properties: {param: {const: delay}}}
              then: {properties: {values: {items: {type: integer, minimum: 0}}}}
        sample_trial: {$ref: "#/$defs/index"}
        collapse_drop: {$ref: "#/$defs/positive", description: "m below the standing height that counts as collapsed"}
        hold_window: {$ref: "#/$defs/positive", description: "s at the end of the run whose tracking error is the hold-phase error"}
        babbling_durations: {type: array, minItems: 1, uniqueItems: true, items: {$ref: "#/$defs/positive"}, description: "s of babbling per learner line (each once: a learner is keyed by its duration)"}
        refinements: {$ref: "#/$defs/count", description: "runs per learner in a refinement study"}
        new_task_each_refinement: {type: boolean}
        rows: {type: array, minItems: 1, items: {$ref: "#/$defs/row"}}
      allOf:
        - if: {properties: {kind: {const: refinement}}}
          then: {required: [babbling_durations, refinements, new_task_each_refinement, rows]}
        - if: {properties: {task: {const: cyclical}}}
          then: {properties: {task_params: {$ref: "#/$defs/cyclical_params"}}}
        - if: {properties: {task: {const: point_to_point}}}
          then: {properties: {task_params: {$ref: "#/$defs/point_to_point_params"}}}
        - if: {properties: {task: {const: posture}}}
          then: {properties: {task_params: {$ref: "#/$defs/posture_params"}}}
  demo:
    type: object
    additionalProperties: false
    required: [babbling_duration, tasks, task, plant, seed_key]
    properties:
      babbling_duration: {$ref: "#/$defs/positive", description: "s of babbling for the demo's map"}
      tasks: {type: integer, minimum: 1, maximum: 10000, description: "random tasks run open- and closed-loop"}
      task: {$ref: "#/$defs/name", description: "a registered task"}
      plant: {$ref: "#/$defs/name", description: "a plant variant"}
      seed_key: {$ref: "#/$defs/seed_word", description: "babbling/map seed key under the root seed"}
  bench:
    type: object
    additionalProperties: false
    required: [trials, task, babbling_duration, rollout_threads, train_samples, train_maps, train_epochs, repeats]
    properties:
      trials: {type: integer, minimum: 1, maximum: 100000, description: "closed-loop trials in lockstep"}
      task: {$ref: "#/$defs/name", description: "a registered task"}
      babbling_duration: {$ref: "#/$defs/positive", description: "s of babbling for the map"}
      rollout_threads: {$ref: "#/$defs/count"}
      train_samples: {type: integer, minimum: 1, maximum: 100000000}
      train_maps: {type: array, minItems: 1, items: {$ref: "#/$defs/count"}, description: "maps K per training benchmark"}
      train_epochs: {$ref: "#/$defs/count"}
      repeats: {$ref: "#/$defs/count", description: "best-of repeats"}
  calibration:
    type: object
    additionalProperties: false
    required: [plant, trials, seconds, repeats]
    description: "the physics floor of a run (report provenance)"
    properties:
      plant: {$ref: "#/$defs/name", description: "a plant variant"}
      trials: {$ref: "#/$defs/count", description: "rollouts of one calibration"}
      seconds: {$ref: "#/$defs/positive", description: "simulated s per rollout"}
      repeats: {$ref: "#/$defs/count", description: "best-of repeats"}
  palette:
    type: object
    additionalProperties: false
    required: [open, closed, desired, muscles]
    properties:
      open: {$ref: "#/$defs/hex"}
      closed: {$ref: "#/$defs/hex"}
      desired: {$ref: "#/$defs/hex"}
      ol_with_cl_map: {$ref: "#/$defs/hex"}
      cl_with_ol_map: {$ref: "#/$defs/hex"}
      published: {$ref: "#/$defs/hex"}
      muscles: {type: array, items: {$ref: "#/$defs/hex"}, minItems: 3, maxItems: 3}
  reference:
    type: object
    additionalProperties: false
    properties:
      physical:
        type: object
        additionalProperties: false
        required: [units]
        properties:
          units: {enum: [deg, rad]}
          cycle_period:
            type: object
            additionalProperties: false
            properties:
              period: {type: array, items: {$ref: "#/$defs/positive"}}
              open: {type: array, items: {type: number}}
              closed: {type: array, items: {type: number}}
          mean_sd:
            type: object
            additionalProperties: false
            properties:
              open: {type: object, additionalProperties: {$ref: "#/$defs/range"}}
              closed: {type: object, additionalProperties: {$ref: "#/$defs/range"}}
      simulation:
        type: object
        additionalProperties: false
        required: [units, approximate, mean]
        properties:
          units: {enum: [deg, rad]}
          approximate: {type: boolean}
          mean:
            type: object
            additionalProperties: false
            properties:
              open: {$ref: "#/$defs/per_experiment_number"}
              closed: {$ref: "#/$defs/per_experiment_number"}
  stats:
    type: object
    additionalProperties: false
    description: "checked further by g2p.analysis.stats"
    properties:
      experiment: {$ref: "#/$defs/name"}
      metric: {$ref: "#/$defs/name"}
      alpha: {$ref: "#/$defs/level"}
      ci_level: {$ref: "#/$defs/level"}
      n_boot: {$ref: "#/$defs/n_boot"}
      bootstrap_seed: {$ref: "#/$defs/seed_word"}
      bootstrap_max_values: {$ref: "#/$defs/count", description: "resampled values a bootstrap holds at once"}
      tests: {$ref: "#/$defs/names"}
      wilcoxon:
        type: object
        additionalProperties: false
        properties:
          zero_method: {enum: [wilcox, pratt, zsplit]}
          method: {enum: [auto, exact, asymptotic]}
      labels:
        type: object
        additionalProperties: false
        properties:
          controller: {type: object, additionalProperties: {$ref: "#/$defs/name"}}
          map: {type: object, additionalProperties: {$ref: "#/$defs/name"}}
      pairs:
        type: array
        minItems: 1
        items:
          type: object
          additionalProperties: false
          required: [id, a, b]
          properties:
            id: {$ref: "#/$defs/name"}
            a: {type: object, additionalProperties: false, required: [controller, map], properties: {controller: {type: string}, map: {type: string}}}
            b: {type: object, additionalProperties: false, required: [controller, map], properties: {controller: {type: string}, map: {type: string}}}
            published_anova_p: {type: [number, "null"], minimum: 0, maximum: 1}
            paper_text_p: {type: [number, "null"], minimum: 0, maximum: 1}
  figures:
    type: object
    additionalProperties: false
    properties:
      dpi: {type: integer, minimum: 10, maximum: 1200, description: "dots per inch of the PNGs"}
      font_size: {$ref: "#/$defs/positive"}
      line_width: {$ref: "#/$defs/positive"}
      marker_size: {$ref: "#/$defs/positive"}
      sd_alpha: {$ref: "#/$defs/fraction"}
      thin_alpha: {$ref: "#/$defs/fraction", description: "opacity of per-learner lines and dots"}
      sample_learner: {type: integer, minimum: 0, description: "learner whose sample trial sample-run figures draw"}
      extrapolation_mark: {$ref: "#/$defs/fraction", description: "outside_training above which a figure (refinement, babbling duration, delay, PI gains) marks a run"}
      learners:
        type: object
        additionalProperties: false
        properties:
          experiments: {type: array, items: {type: array, minItems: 2, maxItems: 2, items: {type: string}}}
      sizes: {type: object, additionalProperties: {oneOf: [{$ref: "#/$defs/size"}, {$ref: "#/$defs/positive"}]}}
      colors: {type: object, additionalProperties: {$ref: "#/$defs/colour"}}
      labels: {type: object, additionalProperties: {type: string}}
      experiments: {type: object, additionalProperties: {$ref: "#/$defs/name"}}
      paper_figures: {type: object, additionalProperties: {type: integer, minimum: 1}, description: "figure kind -> the paper figure it reproduces (its title says so)"}
      rows:
        type: array
        items:
          type: object
          additionalProperties: false
          required: [controller, map, label]
          properties:
            controller: {enum: [open, closed]}
            map: {enum: [ol_map, cl_map]}
            label: {type: string}
      sample_runs:
        type: object
        additionalProperties:
          type: object
          additionalProperties: false
          required: [paper_figure, chassis]
          properties:
            paper_figure:
              description: "the paper figure the sample run reproduces (its title says so); null: none (a new experiment's)"
              oneOf: [{$ref: "#/$defs/count"}, {type: "null"}]
            chassis: {$ref: "#/$defs/names"}
      across_tasks:
        type: object
        additionalProperties: false
        properties:
          experiments: {type: array, items: {type: array, items: {$ref: "#/$defs/name"}, minItems: 2, maxItems: 2}}
          refinement:
            type: object
            additionalProperties: false
            properties:
              experiment: {$ref: "#/$defs/name"}
              label: {type: string}
              rows: {type: object, additionalProperties: false, properties: {open: {enum: [ol_map, cl_map]}, closed: {enum: [ol_map, cl_map]}}}
          show_physical: {type: boolean}
          show_published_simulation: {type: boolean}
      refinement_curves: {$ref: "#/$defs/names"}
      last_refinement_box: {$ref: "#/$defs/names"}
      p_value_test: {$ref: "#/$defs/name", description: "one of stats.tests, whose p-value the box plots show"}
      pi_sensitivity: {type: object, additionalProperties: false, properties: {log_y: {type: boolean}}}
      babbling_duration:
        type: object
        additionalProperties: false
        properties:
          error_bars: {$ref: "#/$defs/count", description: "refinements that get mean ± sd error bars"}
          offset: {$ref: "#/$defs/nonnegative", description: "refinements between neighbouring durations' error bars"}
  record:
    type: object
    additionalProperties: false
    description: "checked further by g2p.record.settings"
    properties:
      babbling:
        type: object
        additionalProperties: false
        properties:
          window: {$ref: "#/$defs/positive", description: "s of babbling drawn"}
          region_task: {type: string, description: "task whose angle ranges outline the coverage"}
          coverage_every: {$ref: "#/$defs/count"}
      summary:
        type: object
        additionalProperties: false
        properties:
          mean_width: {$ref: "#/$defs/positive", description: "px"}
          sd_tint: {$ref: "#/$defs/fraction"}
          member_tint: {$ref: "#/$defs/fraction"}
      training:
        type: object
        additionalProperties: false
        properties:
          window: {$ref: "#/$defs/positive", description: "s of held-out babbling"}
      sample:
        type: object
        additionalProperties: false
        properties:
          evaluation: {oneOf: [{const: all}, {$ref: "#/$defs/names"}]}
          refinement: {oneOf: [{const: all}, {$ref: "#/$defs/names"}]}
          trial: {oneOf: [{const: sample_trial}, {$ref: "#/$defs/index"}]}
          learner: {$ref: "#/$defs/index"}
          refinement_every: {$ref: "#/$defs/count"}
          summaries: {oneOf: [{const: all}, {$ref: "#/$defs/names"}]}
          diverged: {enum: [skip, fail]}
      max_conditions: {oneOf: [{type: "null"}, {$ref: "#/$defs/count"}]}
      decimate:
        type: object
        additionalProperties: false
        properties: {pose_every: {$ref: "#/$defs/count"}, signal_every: {$ref: "#/$defs/count"},
                     across_refinements: {$ref: "#/$defs/count"}}
      layout:
        type: object
        additionalProperties: false
        properties:
          run_spacing: {$ref: "#/$defs/nonnegative"}
          floor_margin: {$ref: "#/$defs/nonnegative"}
          floor_thickness: {$ref: "#/$defs/nonnegative"}
          label_lift: {$ref: "#/$defs/nonnegative"}
          label_stagger: {$ref: "#/$defs/nonnegative"}
      pose_tolerance: {$ref: "#/$defs/positive"}
      style:
        type: object
        additionalProperties: false
        properties:
          tendon_radius: {$ref: "#/$defs/positive"}
          tendon_idle: {$ref: "#/$defs/rgb"}
          foot_radius: {$ref: "#/$defs/positive"}
          label_dot_radius: {$ref: "#/$defs/positive"}
          coverage_radius: {$ref: "#/$defs/positive", description: "rad"}
          joint_path_radius: {$ref: "#/$defs/positive", description: "rad"}
          desired_lift: {$ref: "#/$defs/fraction"}
          desired_alpha: {type: integer, minimum: 0, maximum: 255}
          desired_width: {$ref: "#/$defs/positive", description: "px"}
          ghost_alpha: {type: integer, minimum: 0, maximum: 255}
          run_width: {$ref: "#/$defs/positive", description: "px"}
          condition_tint: {$ref: "#/$defs/fraction"}
          activation:
            type: object
            additionalProperties: false
            properties:
              shade: {$ref: "#/$defs/per_loop_fraction"}
              width: {$ref: "#/$defs/per_loop_positive"}
          second_series_shade: {$ref: "#/$defs/fraction"}
      camera:
        type: object
        additionalProperties: false
        properties:
          direction: {$ref: "#/$defs/vec3"}
          distance: {$ref: "#/$defs/nonnegative"}
          distance_per_leg: {$ref: "#/$defs/nonnegative"}
          view_per_leg_on_slide: {type: boolean, description: "on a forward slide each leg gets its own 3-D view"}
      babbling:
        type: object
        additionalProperties: false
        properties:
          window: {$ref: "#/$defs/positive", description: "s"}
          region_task: {$ref: "#/$defs/name"}
          coverage_every: {$ref: "#/$defs/count"}
      summary:
        type: object
        additionalProperties: false
        properties:
          mean_width: {$ref: "#/$defs/positive", description: "px"}
          sd_tint: {$ref: "#/$defs/fraction"}
          member_tint: {$ref: "#/$defs/fraction"}
      training:
        type: object
        additionalProperties: false
        properties:
          window: {$ref: "#/$defs/positive", description: "s"}
      view:
        type: object
        additionalProperties: false
        properties:
          bind: {$ref: "#/$defs/name"}
          web_viewer_port: {type: integer, minimum: 1, maximum: 65535}
          grpc_port: {type: integer, minimum: 1, maximum: 65535}
          screenshot:
            type: object
            additionalProperties: false
            properties:
              browser: {$ref: "#/$defs/name"}
              window: {type: array, items: {$ref: "#/$defs/count"}, minItems: 2, maxItems: 2}
              wait: {$ref: "#/$defs/positive"}
              server_timeout: {$ref: "#/$defs/positive"}
  report:
    type: object
    additionalProperties: false
    description: "checked further by g2p.report.settings (each claim's parameters)"
    properties:
      bootstrap:
        type: object
        additionalProperties: false
        required: [n_boot, ci_level, seed, small_sample]
        properties:
          n_boot: {$ref: "#/$defs/n_boot"}
          ci_level: {$ref: "#/$defs/level"}
          seed: {$ref: "#/$defs/seed_word"}
          small_sample: {type: integer, minimum: 1, description: "units below which a smaller run's intervals are called too few to be evidence"}
      order: {$ref: "#/$defs/names"}
      claims: {type: object, minProperties: 1, additionalProperties: {$ref: "#/$defs/claim"}}
      published_simulation:
        type: object
        additionalProperties:
          type: object
          additionalProperties:
            type: object
            additionalProperties: false
            required: [row, first, last]
            properties: {row: {$ref: "#/$defs/row"}, first: {type: number}, last: {type: number}}
      side_by_side:
        type: object
        additionalProperties: false
        properties: {tasks: {$ref: "#/$defs/names"}, cycle_period: {$ref: "#/$defs/name"}}
      robustness:
        type: object
        additionalProperties: false
        properties: {seeds: {type: array, minItems: 1, items: {$ref: "#/$defs/seed_word"}}, ci_level: {$ref: "#/$defs/level"}}
