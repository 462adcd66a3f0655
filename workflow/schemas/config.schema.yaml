$schema: "https://json-schema.org/draft/2020-12/schema"
description: >
  The resolved g2p configuration (composed from conf/ by g2p.config). Checked when the
  workflow loads; g2p.config adds the checks a schema cannot express (registered tasks,
  delays against run lengths, sampleable cycle periods).
type: object
required: [seed, plant, babbling, map, controller, refinement, experiment, pipeline]
properties:
  seed: {type: integer, minimum: 0, description: "root seed of every generator"}
  plant:
    type: object
    required: [timestep, solver_tolerance, variants]
    properties:
      timestep: {type: number, exclusiveMinimum: 0, description: "physics step, s"}
      solver_tolerance: {type: number, exclusiveMinimum: 0}
      variants:
        type: object
        minProperties: 1
        additionalProperties:
          type: object
          required: [chassis_z, chassis_mass]
          properties:
            chassis_z: {type: number}
            chassis_mass: {type: number, exclusiveMinimum: 0}
  babbling:
    type: object
    required: [duration, switch_probability, drop_samples, plant]
    properties:
      duration: {type: number, exclusiveMinimum: 0, description: "s of babbling"}
      switch_probability: {type: number, minimum: 0, maximum: 1}
      drop_samples: {type: integer, minimum: 0}
      plant: {type: string}
  map:
    type: object
    required: [hidden, learning_rate, batch_size, alpha, max_epochs, tol, n_iter_no_change, dtype]
    properties:
      hidden: {type: integer, minimum: 1}
      learning_rate: {type: number, exclusiveMinimum: 0}
      batch_size: {type: integer, minimum: 1}
      alpha: {type: number, minimum: 0}
      max_epochs: {type: integer, minimum: 1}
      tol: {type: number, minimum: 0}
      n_iter_no_change: {type: integer, minimum: 1}
      dtype: {enum: [float32, float64]}
      standardize: {type: boolean}
  controller:
    type: object
    required: [P, I, delay]
    properties:
      P: {type: array, items: {type: number}, minItems: 2, maxItems: 2, description: "proportional gains (hip, knee)"}
      I: {type: array, items: {type: number}, minItems: 2, maxItems: 2, description: "integral gains (hip, knee)"}
      delay: {type: integer, minimum: 0, description: "sensory delay, physics steps"}
  refinement:
    type: object
    required: [drop_fraction, warm_start]
    properties:
      drop_fraction: {type: number, minimum: 0, exclusiveMaximum: 1, description: "share of each run dropped before it is learned from"}
      warm_start: {type: boolean}
  pipeline:
    type: object
    required: [shard_size]
    properties:
      shard_size: {type: integer, minimum: 1, description: "trials per evaluate job"}
      refine_shard_size: {type: integer, minimum: 1, description: "trials per refine job"}
      torch_threads: {type: integer, minimum: 1, description: "torch intra-op threads per job"}
  experiment:
    type: object
    additionalProperties:
      type: object
      required: [number, kind, plant, trials, task]
      properties:
        number: {type: integer}
        kind: {enum: [evaluation, refinement]}
        plant: {type: string}
        trials: {type: integer, minimum: 1, description: "tasks (trials) in the experiment"}
        task: {type: string}
        sample_trial: {type: integer, minimum: 0}
        refinements: {type: integer, minimum: 1, description: "runs per learner in a refinement study"}
        babbling_durations:
          type: array
          minItems: 1
          items: {type: number, exclusiveMinimum: 0}
          description: "s of babbling per learner line"
