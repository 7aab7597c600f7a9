# Screening with the fast linear train model (trackuq.decisions.screening, docs/line.md): the
# frequency-response functions of each screened class identified once, its margin measured on
# calibration stretch-inspections run with both models, and per inspection after tau 0 a
# checkpoint that decides it on the fast model or sends it to the train chunks.


rule identify_fast_model:
    input:
        model=rules.build_global_model.output.model,
        stretches=f"{DATA_DIR}/stretches.csv",
        vehicle=config["vehicle"]["file"],
    output:
        f"{RESULTS}/screening/{{cls}}/frf.npz",
    log:
        f"{LOGS}/identify_fast_model/{{cls}}.log",
    benchmark:
        f"{BENCH}/identify_fast_model/{{cls}}.tsv"
    wildcard_constraints:
        cls="|".join(SCREENING.classes),
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=15,
    params:
        seed=config["seed"],
        line=config["line"],
        speed_kmh=config["vehicle"]["speed_kmh"],
        min_wavelength_m=config["vehicle"]["min_wavelength_m"],
    script:
        "../scripts/identify_fast_model.py"


# The margin of a class: the fast model on the realizations the full model ran for the
# class's calibration stretch-inspections (their chunks up to the first look, always run).
rule measure_screening_margin:
    input:
        frf=rules.identify_fast_model.output[0],
        model=rules.build_global_model.output.model,
        stretches=f"{DATA_DIR}/stretches.csv",
        vehicle=config["vehicle"]["file"],
        samples=lambda wc: calibration_files(wc.cls, "local_samples"),
        chunks=lambda wc: calibration_files(wc.cls, "vehicle"),
    output:
        margin=f"{RESULTS}/screening/{{cls}}/margin.json",
        pairs=f"{RESULTS}/screening/{{cls}}/calibration_pairs.csv",
    log:
        f"{LOGS}/measure_screening_margin/{{cls}}.log",
    benchmark:
        f"{BENCH}/measure_screening_margin/{{cls}}.tsv"
    wildcard_constraints:
        cls="|".join(SCREENING.classes),
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=30,
    params:
        settings=config["screening"],
        calibration=lambda wc: [list(p) for p in CALIBRATION[wc.cls]],
        line=config["line"],
        speed_kmh=config["vehicle"]["speed_kmh"],
        min_wavelength_m=config["vehicle"]["min_wavelength_m"],
        indicators=config["indicators"],
    script:
        "../scripts/measure_screening_margin.py"


# One inspection on the fast model: the same realizations as the train chunks (same seeds, up
# to the cap) and the same output noise; its JSON says whether it is decided (no train chunk)
# or needs the full model, so the chunks are known only once it ran.
checkpoint screen_inspection:
    input:
        model=rules.build_global_model.output.model,
        measurement=TAU_MEASUREMENT,
        delta=rules.search_delta.output.delta,
        stretches=f"{DATA_DIR}/stretches.csv",
        vehicle=config["vehicle"]["file"],
        frf=lambda wc: f"{RESULTS}/screening/{STRETCH_CLASS[wc.stretch]}/frf.npz",
        margin=lambda wc: f"{RESULTS}/screening/{STRETCH_CLASS[wc.stretch]}/margin.json",
        models=stretch_noise_model,
        thresholds=f"{RESULTS}/thresholds.csv",
    output:
        record=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/screening/screening.json",
        c_sim=f"{RESULTS}/stretches/{{stretch}}/tau_{{tau}}/screening/c_sim_fast.csv",
    log:
        f"{LOGS}/screen_inspection/{{stretch}}_tau{{tau}}.log",
    benchmark:
        f"{BENCH}/screen_inspection/{{stretch}}_tau{{tau}}.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=1000,
        runtime=max(5, int(0.01 * SAMPLING.n_realizations) + 5),
    params:
        sampling=config["local_model"],
        evolution=config["evolution"],
        seed=config["seed"],
        line=config["line"],
        speed_kmh=config["vehicle"]["speed_kmh"],
        min_wavelength_m=config["vehicle"]["min_wavelength_m"],
        indicators=config["indicators"],
    script:
        "../scripts/screen_inspection.py"
