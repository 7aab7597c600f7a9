# Monte-Carlo train dynamics (paper section 5.1): each chunk of local-model realizations is
# drawn (the inspection projected on the global model, Eq 15, then Eqs 16, 34) and run through
# the Exudyn train model (built once per job) in one job of minutes; indicators c_1..c_9 per
# realization.


rule run_vehicle:
    input:
        model=rules.build_global_model.output.model,
        measurement=TAU_MEASUREMENT,
        delta=rules.search_delta.output.delta,
        stretches=f"{DATA_DIR}/stretches.csv",
        vehicle=config["vehicle"]["file"],
    output:
        samples=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/local_samples/chunk_{{chunk}}.h5",
        chunk=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/vehicle/chunk_{{chunk}}.h5",
    log:
        f"{LOGS}/run_vehicle/{{stretch}}_tau{{tau}}_chunk{{chunk}}.log",
    benchmark:
        f"{BENCH}/run_vehicle/{{stretch}}_tau{{tau}}_chunk{{chunk}}.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=max(5, int(0.2 * SAMPLING.chunk_size) + 5),
    params:
        # realizations [start, stop) of this chunk; each is seeded by (stretch, tau, index)
        span=lambda wc: chunk_span(int(wc.chunk)),
        seed=config["seed"],
        line=config["line"],
        speed_kmh=config["vehicle"]["speed_kmh"],
        min_wavelength_m=config["vehicle"]["min_wavelength_m"],
        indicators=config["indicators"],
        keep_signals=lambda wc: int(wc.tau) in config["vehicle"]["signal_taus"],
    script:
        "../scripts/run_vehicle.py"


# Adaptive Monte Carlo: after each chunk from the first look, the exceedance decisions of every
# indicator are taken on C_mod (tail model or one-sided count, trackuq.decisions.exceedance,
# the same code as the evolution stage); the look's JSON says whether to stop, so the chunks an
# inspection needs are known only after it ran.
checkpoint decide_sampling:
    input:
        chunks=lambda wc: [
            vehicle_chunk(wc.stretch, wc.tau, c) for c in range(int(wc.look) + 1)
        ],
        models=stretch_noise_model,
        stretches=f"{DATA_DIR}/stretches.csv",
        thresholds=f"{RESULTS}/thresholds.csv",
    output:
        f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/sampling/look_{{look}}.json",
    log:
        f"{LOGS}/decide_sampling/{{stretch}}_tau{{tau}}_look{{look}}.log",
    benchmark:
        f"{BENCH}/decide_sampling/{{stretch}}_tau{{tau}}_look{{look}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=2,
    params:
        sampling=config["local_model"],
        evolution=config["evolution"],
        seed=config["seed"],
    script:
        "../scripts/decide_sampling.py"


# One job per inspection once its sampling stopped (or its screening decided it: then the fast
# model's table stands for the chunks): c_sim.csv and sampling.json, C_mod =
# C_sim exp(B_out) (Eq 20) on the stored C_sim (c_mod.csv), the inspection's figure and its
# projection on the global model with the residuals (projection.json).
rule aggregate_inspection:
    input:
        model=rules.build_global_model.output.model,
        measurement=TAU_MEASUREMENT,
        chunks=lambda wc: sampled_chunks(wc.stretch, wc.tau),
        look=lambda wc: final_look(wc.stretch, wc.tau)[1] or [],
        screened=screened_table,
        margin=screened_margin,
        models=stretch_noise_model,
        stretches=f"{DATA_DIR}/stretches.csv",
        thresholds=f"{RESULTS}/thresholds.csv",
    output:
        c_sim=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/c_sim.csv",
        sampling=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/sampling.json",
        c_mod=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/c_mod.csv",
        projection=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/projection.json",
        figure=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/tau_{{tau}}/indicators.png",
            caption="../report/indicators_at_tau.rst",
            category="{stretch}",
            subcategory=lambda wc: summary.inspection_entry(
                wc.tau, taus_of(wc.stretch)
            ),
        ),
    log:
        f"{LOGS}/aggregate_inspection/{{stretch}}_tau{{tau}}.log",
    benchmark:
        f"{BENCH}/aggregate_inspection/{{stretch}}_tau{{tau}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=2,
    params:
        seed=config["seed"],
    script:
        "../scripts/aggregate_inspection.py"


# The stretch's figures at tau_0 in one job: the density of W^2 and the log-likelihood sections
# of delta (Figures 1, 6), the 90 % bands of the local model's vertical level (Figure 2) and of
# A1(s) (Figure 7).
rule plot_tau0_figures:
    input:
        model=rules.build_global_model.output.model,
        measurement=TAU0_MEASUREMENT,
        delta=rules.search_delta.output.delta,
        samples=lambda wc: local_sample_chunks(wc.stretch, 0),
        chunks=lambda wc: sampled_chunks(wc.stretch, 0),
    output:
        fig1=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig1_pdf_w2.png",
            caption="../report/fig1.rst",
            category="{stretch}",
            subcategory="Local track model",
        ),
        fig6=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig6_loglik_sections.png",
            caption="../report/fig6.rst",
            category="{stretch}",
            subcategory="Local track model",
        ),
        fig2=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig2_band_vertical_tau0.png",
            caption="../report/fig2.rst",
            category="{stretch}",
            subcategory="Local track model",
        ),
        fig7=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig7_band_A1_tau0.png",
            caption="../report/fig7.rst",
            category="{stretch}",
            subcategory="Train dynamics",
        ),
    log:
        f"{LOGS}/plot_tau0_figures/{{stretch}}.log",
    benchmark:
        f"{BENCH}/plot_tau0_figures/{{stretch}}.tsv"
    priority: FIGURE_PRIORITY
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        seed=config["seed"],
    script:
        "../scripts/plot_tau0_figures.py"


rule characterise_vehicle:
    input:
        vehicle=config["vehicle"]["file"],
    output:
        f"{RESULTS}/vehicle/characteristics.json",
    log:
        f"{LOGS}/characterise_vehicle.log",
    benchmark:
        f"{BENCH}/characterise_vehicle.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        line=config["line"],
        speed_kmh=config["vehicle"]["speed_kmh"],
        min_wavelength_m=config["vehicle"]["min_wavelength_m"],
        indicators=config["indicators"],
        characterisation=config["vehicle"]["characterisation"],
    script:
        "../scripts/characterise_vehicle.py"
