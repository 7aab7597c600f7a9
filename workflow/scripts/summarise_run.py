"""The summary page of the report: the answer (ranking in words), the warnings, then the models."""
from trackuq.io import write_text
from trackuq.report import summary
from trackuq.workflow import run_logged

with run_logged(snakemake) as log:
    targets = [p.split("/")[-2] for p in snakemake.input.deltas]
    noise = {p.split("/")[-1].removesuffix(".h5"): p for p in snakemake.input.noise}
    c_sim = {(sid, int(tau)): p for (sid, tau), p in zip(snakemake.params.c_sim_keys,
                                                        snakemake.input.c_sim)}
    page = summary.build_summary(
        snakemake.input.global_model, dict(zip(targets, snakemake.input.deltas)),
        dict(zip(targets, snakemake.input.projections)), noise, c_sim, snakemake.input.ranking,
        list(snakemake.input.campaign_runs),
        snakemake.input.thresholds, data_set=snakemake.params.data_set,
        noise_source=snakemake.params.noise_source,
        noise_model_name=", ".join(snakemake.input.noise), risk_level=snakemake.params.risk_level,
        data_check_path=snakemake.input.data_check, log=log,
        # the train's characteristics (conicity, loads, critical speed, step convergence)
        characteristics_path=getattr(snakemake.input, "characteristics", None))
    write_text(snakemake.output[0], page)
