# Used automatically by `snakemake` in this repository.
rerun-incomplete: true
printshellcmds: false
keep-going: false
