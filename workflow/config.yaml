# Snakemake's own config holds only Hydra overrides; every parameter lives in conf/.
# Example: snakemake --cores all all --config overrides='["preset=quick","experiment.cyclical.trials=5"]'
overrides: []
