# Calibration on generated cases with a known answer (`snakemake calibration`, not part of the
# default run): delta's interval, the output-noise selection, the exceedance decisions of the
# adaptive Monte Carlo and the forecast's band. Every table has the columns topic, check,
# nominal, observed, n_cases, passed, detail; the rule `calibration` makes the report page.

CALIBRATION_TABLES = [
    f"{RESULTS}/calibration/{topic}.csv"
    for topic in ("delta", "output_noise", "decisions", "forecast")
]


rule calibrate_delta:
    input:
        database=DATABASE,
    output:
        f"{RESULTS}/calibration/delta.csv",
    log:
        f"{LOGS}/calibrate_delta.log",
    benchmark:
        f"{BENCH}/calibrate_delta.tsv"
    conda:
        CONDA_ENV
    threads: 2
    resources:
        mem_mb=6000,
        runtime=30,
    params:
        global_model=config["global_model"],
        delta=config["delta"],
        seed=config["seed"],
    script:
        "../scripts/calibrate_delta.py"


rule calibrate_output_noise:
    output:
        f"{RESULTS}/calibration/output_noise.csv",
    log:
        f"{LOGS}/calibrate_output_noise.log",
    benchmark:
        f"{BENCH}/calibrate_output_noise.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=3000,
        runtime=30,
    params:
        settings=config["output_noise"],
        seed=config["seed"],
    script:
        "../scripts/calibrate_output_noise.py"


rule calibrate_decisions:
    output:
        f"{RESULTS}/calibration/decisions.csv",
    log:
        f"{LOGS}/calibration/decisions.log",
    benchmark:
        f"{BENCH}/calibration/decisions.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=10,
    params:
        sampling=config["local_model"],
        evolution=config["evolution"],
        calibration=config["calibration"],
        seed=config["seed"],
    script:
        "../scripts/calibrate_decisions.py"


rule calibrate_forecast:
    output:
        table=f"{RESULTS}/calibration/forecast.csv",
        cases=f"{RESULTS}/calibration/forecast_cases.csv",
    log:
        f"{LOGS}/calibration/forecast.log",
    benchmark:
        f"{BENCH}/calibration/forecast.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=1000,
        runtime=20,
    params:
        evolution=config["evolution"],
        calibration=config["calibration"],
        seed=config["seed"],
    script:
        "../scripts/calibrate_forecast.py"


rule calibration:
    input:
        CALIBRATION_TABLES,
    output:
        report(
            f"{RESULTS}/calibration/calibration.html",
            caption="../report/calibration.rst",
            category="Calibration",
        ),
    log:
        f"{LOGS}/calibration/page.log",
    benchmark:
        f"{BENCH}/calibration/page.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=500,
        runtime=2,
    script:
        "../scripts/calibration_page.py"
