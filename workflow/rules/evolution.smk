# Long-term evolution (paper section 5.2, Figures 8-10), probability of exceeding each threshold
# and the maintenance forecast; the ranking of the target stretches.


rule derive_thresholds:
    input:
        vehicle=config["vehicle"]["file"],
    output:
        f"{RESULTS}/thresholds.csv",
    log:
        f"{LOGS}/derive_thresholds.log",
    benchmark:
        f"{BENCH}/derive_thresholds.tsv"
    priority: SIDE_JOB_PRIORITY
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=2,
    params:
        speed_kmh=config["vehicle"]["speed_kmh"],
        settings=config["thresholds"],
    script:
        "../scripts/derive_thresholds.py"


rule evolve_indicators:
    input:
        c_sim=lambda wc: [
            f"{RESULTS}/stretches/{wc.stretch}/tau_{tau}/c_sim.csv"
            for tau in taus_of(wc.stretch)
        ],
        c_mod=lambda wc: [
            f"{RESULTS}/stretches/{wc.stretch}/tau_{tau}/c_mod.csv"
            for tau in taus_of(wc.stretch)
        ],
        sampling=lambda wc: [
            f"{RESULTS}/stretches/{wc.stretch}/tau_{tau}/sampling.json"
            for tau in taus_of(wc.stretch)
        ],
        inspections=f"{DATA_DIR}/inspections.csv",
        maintenance=maintenance_log(),
        thresholds=rules.derive_thresholds.output[0],
        margin=stretch_margin,
    output:
        summary=f"{RESULTS}/stretches/{{stretch}}/evolution/indicators_by_tau.csv",
        exceedance=f"{RESULTS}/stretches/{{stretch}}/evolution/exceedance.csv",
        forecast=f"{RESULTS}/stretches/{{stretch}}/evolution/forecast.csv",
        curves=f"{RESULTS}/stretches/{{stretch}}/evolution/forecast_curves.csv",
        sampling=report(
            f"{RESULTS}/stretches/{{stretch}}/evolution/sampling.csv",
            caption="../report/sampling.rst",
            category="{stretch}",
            subcategory="Adaptive Monte Carlo",
        ),
    log:
        f"{LOGS}/evolve_indicators/{{stretch}}.log",
    benchmark:
        f"{BENCH}/evolve_indicators/{{stretch}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=10,
    params:
        taus=lambda wc: taus_of(wc.stretch),
        settings=config["evolution"],
        seed=config["seed"],
    script:
        "../scripts/evolve_indicators.py"


rule plot_evolution:
    input:
        c_sim=lambda wc: [
            f"{RESULTS}/stretches/{wc.stretch}/tau_{tau}/c_sim.csv"
            for tau in taus_of(wc.stretch)
        ],
        c_mod=lambda wc: [
            f"{RESULTS}/stretches/{wc.stretch}/tau_{tau}/c_mod.csv"
            for tau in taus_of(wc.stretch)
        ],
        summary=rules.evolve_indicators.output.summary,
        exceedance=rules.evolve_indicators.output.exceedance,
        forecast=rules.evolve_indicators.output.forecast,
        curves=rules.evolve_indicators.output.curves,
        thresholds=rules.derive_thresholds.output[0],
        inspections=f"{DATA_DIR}/inspections.csv",
    output:
        fig8=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig8_pdfs_tau0_tauK.png",
            caption="../report/fig8.rst",
            category="{stretch}",
            subcategory="Long-term evolution",
        ),
        fig9=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig9_pdfs_over_tau.png",
            caption="../report/fig9.rst",
            category="{stretch}",
            subcategory="Long-term evolution",
        ),
        fig10=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/fig10_mean_band.png",
            caption="../report/fig10.rst",
            category="{stretch}",
            subcategory="Long-term evolution",
        ),
        exceedance=report(
            f"{RESULTS}/stretches/{{stretch}}/figures/exceedance_forecast.png",
            caption="../report/exceedance.rst",
            category="{stretch}",
            subcategory="Long-term evolution",
        ),
    log:
        f"{LOGS}/plot_evolution/{{stretch}}.log",
    benchmark:
        f"{BENCH}/plot_evolution/{{stretch}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        taus=lambda wc: taus_of(wc.stretch),
        fig9_taus=config["figure9_taus"],
    script:
        "../scripts/plot_evolution.py"


rule rank_stretches:
    input:
        forecasts=expand(
            f"{RESULTS}/stretches/{{stretch}}/evolution/forecast.csv", stretch=TARGETS
        ),
        deltas=expand(f"{RESULTS}/stretches/{{stretch}}/delta.json", stretch=TARGETS),
        models=noise_models,
        stretches=f"{DATA_DIR}/stretches.csv",
    output:
        f"{RESULTS}/maintenance_ranking.csv",
    log:
        f"{LOGS}/rank_stretches.log",
    benchmark:
        f"{BENCH}/rank_stretches.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=2,
    script:
        "../scripts/rank_stretches.py"


rule report_answer:
    input:
        ranking=rules.rank_stretches.output[0],
    output:
        report(
            f"{RESULTS}/answer.html",
            caption="../report/answer.rst",
            category="1. Answer: maintenance ranking and summary",
        ),
    log:
        f"{LOGS}/report_answer.log",
    benchmark:
        f"{BENCH}/report_answer.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=2,
    params:
        risk_level=config["evolution"]["risk_level"],
        no_output_noise=NOISE_SOURCE == "none",
    script:
        "../scripts/report_answer.py"


rule summarise_run:
    input:
        global_model=rules.build_global_model.output.summary,
        data_check=DATA_CHECK,
        deltas=expand(f"{RESULTS}/stretches/{{stretch}}/delta.json", stretch=TARGETS),
        projections=expand(
            f"{RESULTS}/stretches/{{stretch}}/projection.csv", stretch=TARGETS
        ),
        noise=noise_models,
        # input functions, not lists: beside other rules' outputs, a listed input is hashed
        # by Snakemake once per file in it (millions of hashes for a line's 2,600 inspections)
        c_sim=lambda wc: target_inspection_files("c_sim.csv"),
        c_mod=lambda wc: target_inspection_files("c_mod.csv"),
        ranking=rules.rank_stretches.output[0],
        thresholds=rules.derive_thresholds.output[0],
        characteristics=f"{RESULTS}/vehicle/characteristics.json",
        campaign_runs=(
            [f"{RESULTS}/campaign/simulated_runs/{c}.csv" for c in NOISE_CLASSES]
            if NOISE_SOURCE == "campaign"
            else []
        ),
    output:
        report(
            f"{RESULTS}/summary.html",
            caption="../report/summary.rst",
            category="1. Answer: maintenance ranking and summary",
        ),
    log:
        f"{LOGS}/summarise_run.log",
    benchmark:
        f"{BENCH}/summarise_run.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=2,
    params:
        c_sim_keys=[[sid, tau] for sid in TARGETS for tau in taus_of(sid)],
        data_set=DATA_SET,
        noise_source=NOISE_SOURCE,
        risk_level=config["evolution"]["risk_level"],
    script:
        "../scripts/summarise_run.py"


rule plot_line_view:
    input:
        summaries=expand(
            f"{RESULTS}/stretches/{{stretch}}/evolution/indicators_by_tau.csv",
            stretch=TARGETS,
        ),
        exceedance=expand(
            f"{RESULTS}/stretches/{{stretch}}/evolution/exceedance.csv",
            stretch=TARGETS,
        ),
        ranking=rules.rank_stretches.output[0],
        thresholds=rules.derive_thresholds.output[0],
        stretches=f"{DATA_DIR}/stretches.csv",
        maintenance=maintenance_log,
    output:
        figure=report(
            f"{RESULTS}/figures/line_view.png",
            caption="../report/line_view.rst",
            category="1. Answer: maintenance ranking and summary",
        ),
        table=f"{RESULTS}/line_view.csv",
    log:
        f"{LOGS}/plot_line_view.log",
    benchmark:
        f"{BENCH}/plot_line_view.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/plot_line_view.py"
