# Model-error output noise (paper section 4.3): B_out identified per curvature class from the
# campaign pairs (c_exp, c_sim) with a polynomial chaos expansion (Eqs 26-33), applied to every
# realization of every target stretch and inspection (C_mod = C_sim exp(B_out), Eq 20) by
# aggregate_inspection (dynamics.smk).


wildcard_constraints:
    cls="|".join(CURVATURE_CLASSES),


rule identify_output_noise:
    input:
        pairs=f"{RESULTS}/campaign/pairs/{{cls}}.csv",
    output:
        f"{RESULTS}/output_noise/{{cls}}.h5",
    log:
        f"{LOGS}/identify_output_noise/{{cls}}.log",
    benchmark:
        f"{BENCH}/identify_output_noise/{{cls}}.tsv"
    conda:
        CONDA_ENV
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        settings=config["output_noise"],
    script:
        "../scripts/identify_output_noise.py"


rule plot_output_noise:
    input:
        model=rules.identify_output_noise.output[0],
        pairs=f"{RESULTS}/campaign/pairs/{{cls}}.csv",
    output:
        fig4=report(
            f"{RESULTS}/output_noise/figures/fig4_err_{{cls}}.png",
            caption="../report/fig4.rst",
            category="Output noise",
            subcategory="{cls}",
        ),
        fig5=report(
            f"{RESULTS}/output_noise/figures/fig5_joint_c1_c2_{{cls}}.png",
            caption="../report/fig5.rst",
            category="Output noise",
            subcategory="{cls}",
        ),
        marginals=report(
            f"{RESULTS}/output_noise/figures/marginals_{{cls}}.png",
            caption="../report/noise_marginals.rst",
            category="Output noise",
            subcategory="{cls}",
        ),
    log:
        f"{LOGS}/plot_output_noise/{{cls}}.log",
    benchmark:
        f"{BENCH}/plot_output_noise/{{cls}}.tsv"
    conda:
        CONDA_ENV
    resources:
        mem_mb=2000,
        runtime=5,
    params:
        seed=config["seed"],
    script:
        "../scripts/plot_output_noise.py"
