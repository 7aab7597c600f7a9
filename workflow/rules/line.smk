# The line: synthetic data (when no data folder is given), the start check of the data, the
# global model, line figures.

if SYNTHETIC:

    # the line is generated once (its fields are correlated along it); its inspection files
    # are written in blocks of stretches (SYNTHESIS_BLOCK), one rule per block
    rule synthesise_line:
        output:
            tables=line_tables(),
            maintenance=MAINTENANCE,
            fields=SYNTHETIC_FIELDS,
        log:
            f"{LOGS}/synthesise_line.log",
        benchmark:
            f"{BENCH}/synthesise_line.tsv"
        conda:
            CONDA_ENV
        resources:
            mem_mb=2000,
            runtime=10,
        params:
            settings=SYNTHETIC_SETTINGS,
        script:
            "../scripts/synthesise_line.py"

    for _block, _ids in enumerate(synthesis_blocks()):

        rule:
            name:
                f"synthesise_stretches_{_block}"
            input:
                fields=SYNTHETIC_FIELDS,
            output:
                measurements=block_measurements(_ids),
            log:
                f"{LOGS}/synthesise_stretches/block_{_block}.log",
            benchmark:
                f"{BENCH}/synthesise_stretches/block_{_block}.tsv"
            conda:
                CONDA_ENV
            resources:
                mem_mb=1000,
                runtime=5,
            params:
                settings=SYNTHETIC_SETTINGS,
                stretches=_ids,
            script:
                "../scripts/synthesise_stretches.py"


rule check_data:
    input:
        tables=line_tables(),
        maintenance=maintenance_log(),
        measurements=all_measurements(),
    output:
        DATA_CHECK,
    log:
        f"{LOGS}/check_data.log",
    benchmark:
        f"{BENCH}/check_data.tsv"
    # the first job of a run: every problem of every file, listed before the long jobs start
    priority: 100
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=10,
    params:
        targets=TARGETS,
    script:
        "../scripts/check_data.py"


# The global model's database gathered in one file: the line's model (asked for by every
# stretch's jobs) then has one input instead of every record, and Snakemake compares each of
# those requests against that one input.
rule collect_database:
    input:
        measurements=database_measurements(),
    output:
        DATABASE,
    log:
        f"{LOGS}/collect_database.log",
    benchmark:
        f"{BENCH}/collect_database.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=10,
    script:
        "../scripts/collect_database.py"


rule build_global_model:
    input:
        database=DATABASE,
    output:
        model=f"{RESULTS}/global_model/global_model.h5",
        summary=f"{RESULTS}/global_model/summary.json",
    log:
        f"{LOGS}/build_global_model.log",
    benchmark:
        f"{BENCH}/build_global_model.tsv"
    conda:
        CONDA_ENV
    # peak 0.46 GB on the embedded 200-stretch line (2,600 records; docs/validation.md)
    resources:
        mem_mb=2000,
        runtime=20,
    params:
        settings=config["global_model"],
    script:
        "../scripts/build_global_model.py"


rule plot_line_section:
    input:
        stretches=LINE_TABLES["stretches"],
    output:
        report(
            f"{RESULTS}/figures/fig3_line_section.png",
            caption="../report/fig3.rst",
            category="Line",
        ),
    log:
        f"{LOGS}/plot_line_section.log",
    benchmark:
        f"{BENCH}/plot_line_section.tsv"
    priority: FIGURE_PRIORITY
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=5,
    script:
        "../scripts/plot_line_section.py"


if SYNTHETIC:

    rule plot_synthetic_psd:
        input:
            tables=line_tables(),
            measurements=all_measurements_ancient(),
        output:
            report(
                f"{RESULTS}/figures/synthetic_psd.png",
                caption="../report/synthetic_psd.rst",
                category="Line",
            ),
        log:
            f"{LOGS}/plot_synthetic_psd.log",
        benchmark:
            f"{BENCH}/plot_synthetic_psd.tsv"
        # not FIGURE_PRIORITY: while a job waits, Snakemake sizes its inputs at every
        # scheduling pass (about one a second), and this one reads every record of the line
        # (docs/validation.md, "The scheduler's passes")
        conda:
            CONDA_ENV
        resources:
            mem_mb=2000,
            runtime=5,
        params:
            settings=SYNTHETIC_SETTINGS,
        script:
            "../scripts/plot_synthetic_psd.py"
