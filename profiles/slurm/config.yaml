# SLURM cluster profile: `snakemake --profile profiles/slurm`
# (snakemake-executor-plugin-slurm, pinned in pyproject.toml). Point it at your cluster by
# setting slurm_partition and slurm_account below (or --default-resources on the command line),
# and check the limits in the README's cluster section. Sizes: config/cluster.yaml.
executor: slurm
jobs: 200
latency-wait: 60
rerun-incomplete: true
scheduler: greedy
# a job that fails (node lost, scancel, time limit) is submitted once more; the runtimes below
# grow with the attempt, so a job killed at its time limit gets twice the time
retries: 1
configfiles:
  - config/config.yaml
  - config/cluster.yaml
# Job states from squeue: works with or without an accounting database (sacct needs slurmdbd).
# The plugin checks that MinJobAge >= 3 x the first status-check delay (SLURM's default
# MinJobAge of 300 s is enough) and falls back to sacct otherwise.
slurm-status-command: squeue
default-resources:
  slurm_partition: ""          # site-specific: your partition (empty: the cluster's default)
  slurm_account: ""            # site-specific: your account (empty: none or the plugin's guess)
  mem_mb: 1000
  runtime: 10
# Measured costs (python benchmarks/bench_job_sizes.py over the results/benchmarks and logs of
# a default run; README "Cost model"), for the chunk sizes of config/cluster.yaml: runtime is
# 3x the predicted time (chunked rules: 200 realizations x 4.5 CPU-s or 150 campaign runs x
# 8 CPU-s, plus the job's start-up: the train before its linear suspensions; with them a chunk
# takes about half, so these limits keep a 5-6x margin), at least 5 min, doubled on a retry;
# mem_mb is 2x the script's peak RSS
# plus the two Snakemake processes of the SLURM job step (280 MB each), rounded up to 500 MB.
set-resources:
  build_global_model:
    mem_mb: 1500
    runtime: "10 * attempt"
  search_delta:
    mem_mb: 1500
    runtime: "20 * attempt"
  run_vehicle:
    mem_mb: 1500
    runtime: "45 * attempt"
  run_reference_train:
    mem_mb: 1500
    runtime: "60 * attempt"
  simulate_campaign:
    mem_mb: 1500
    runtime: "60 * attempt"
  # measured at 20,000 samples (40 s, 160 MB); output_noise.n_samples = 100,000 here: scaled
  # linearly, an estimate (11 min, 800 MB)
  identify_output_noise:
    mem_mb: 3000
    runtime: "30 * attempt"
# Job groups: a chain of short jobs goes to the scheduler as one job (one submission, one
# Snakemake start on the node instead of one per job). Each group is a connected part of the
# DAG: per stretch (the evolution and its figures) or per curvature class (the output noise and
# its figure). A chunk's sampling and train run, an inspection's aggregation, output noise and
# figure, and the delta search's two grids are one rule each already.
groups:
  evolve_indicators: stretch
  plot_evolution: stretch
  identify_output_noise: output_noise
  plot_output_noise: output_noise
