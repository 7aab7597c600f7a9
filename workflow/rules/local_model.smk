# The local model of each target stretch: delta by maximum likelihood (Eqs 12-14, coarse then
# refined grid), the projection residuals of its inspections. Each inspection's projection
# (Eq 15) and realizations (Eqs 16, 34) are made by the train's chunk jobs, its projection.json
# by aggregate_inspection (dynamics.smk).


rule tabulate_projection_residuals:
    input:
        projections=lambda wc: [
            f"{RESULTS}/stretches/{wc.stretch}/tau_{tau}/projection.json"
            for tau in taus_of(wc.stretch)
        ],
        model=rules.build_global_model.output.model,
    output:
        f"{RESULTS}/stretches/{{stretch}}/projection.csv",
    log:
        f"{LOGS}/tabulate_projection_residuals/{{stretch}}.log",
    benchmark:
        f"{BENCH}/tabulate_projection_residuals/{{stretch}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=2,
    script:
        "../scripts/tabulate_projection_residuals.py"


rule search_delta:
    # the coarse grid then the refined grid around its optimum, one job (the second stage
    # cannot start before the first ends, so two jobs only paid a second start)
    input:
        model=rules.build_global_model.output.model,
        measurement=TAU0_MEASUREMENT,
    output:
        coarse=f"{RESULTS}/stretches/{{stretch}}/delta_coarse.json",
        delta=f"{RESULTS}/stretches/{{stretch}}/delta.json",
    log:
        f"{LOGS}/search_delta/{{stretch}}.log",
    benchmark:
        f"{BENCH}/search_delta/{{stretch}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        settings=config["delta"],
        seed=config["seed"],
    script:
        "../scripts/search_delta.py"
