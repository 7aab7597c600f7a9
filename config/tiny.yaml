# A smoke run of the whole workflow on a tiny line, by hand, in under a minute on 2 cores
# (docs/validation.md, "The tiny run under a minute"):
#   snakemake --cores 2 --configfile config/tiny.yaml
# One target stretch of 100 m on a line of four, three inspections, two realizations per
# inspection, no model-error noise (no campaign) and the train characterised without its
# nonlinear runs and step convergence (vehicle.characterisation: linear): every stage runs, and
# every answer is "not enough evidence", as two realizations must. Results go where the default
# run's go (results/synthetic).
targets: [S0003]
synthetic:
  n_stretches: 4
  stretch_length_m: 100.0
  n_inspections: 3
  envelope_length_m: 300.0
delta: {n_coarse: 400, n_refined: 1000, coarse_step: 0.2, refined_step: 0.1, refined_half_width: 0.2}
local_model: {n_realizations: 2, chunk_size: 2, adaptive: false, min_realizations: 2}
output_noise_model: none
vehicle: {characterisation: linear}
evolution: {n_draws: 50}
figure9_taus: [0, 2]
