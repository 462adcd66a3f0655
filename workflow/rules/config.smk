# The resolved config, snapshotted beside the artifacts.


# The resolved config snapshot is a job's output (rerun when the config's hash changes), so only a
# run that holds the lock writes it; a dry run, --unlock or a run refused by the lock leaves it be.
localrules: config_snapshot


rule config_snapshot:
    output:
        g2p_paths.CONFIG_SNAPSHOT,
    log:
        "logs/config_snapshot/config_snapshot.log",
    priority: 100  # first: its time stamp marks the run's start (the report's physics-floor ratio)
    params:
        config_hash=g2p_config.config_hash(CFG),
    run:
        snapshot_config(CFG, output[0])
