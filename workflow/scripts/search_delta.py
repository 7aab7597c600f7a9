"""delta by maximum likelihood (paper section 5.1): the coarse grid over the whole domain with
the profile-likelihood interval of each component, then the refined grid around the coarse
optimum (the interval stays the coarse stage's: the refined window is narrower than it)."""
import json

from trackuq import seeds
from trackuq.data import measurements
from trackuq.io import write_json
from trackuq.track_model import global_model, local_model
from trackuq.workflow import run_logged

with run_logged(snakemake) as log:
    sid = snakemake.wildcards.stretch
    model = global_model.GlobalModel.load(snakemake.input.model)
    x0 = measurements.read_measurement(snakemake.input.measurement, model.length_m, model.step_m)
    settings = local_model.DeltaSettings.from_config(dict(snakemake.params.settings))
    rng = seeds.rng(snakemake.params.seed, "delta_coarse", sid)
    coarse = local_model.search_delta_coarse(model, x0, settings, rng)
    log.info("delta_coarse = %s, max log-likelihood %.4f, %d %% interval %s (reference %s, "
             "%d records)", coarse["delta"], coarse["max_loglik"],
             round(100 * settings.interval_level), coarse["delta_interval"], settings.reference,
             coarse["reference_records"])
    write_json(snakemake.output.coarse, coarse)
    with open(snakemake.output.coarse) as fh:  # the refined stage reads the coarse one as stored
        coarse = json.load(fh)
    rng = seeds.rng(snakemake.params.seed, "delta_refined", sid)
    result = local_model.search_delta_refined(model, x0, coarse, settings, rng)
    log.info("delta_opt = %s, max log-likelihood %.4f, interval %s", result["delta_opt"],
             result["max_loglik"], result["delta_interval"])
    write_json(snakemake.output.delta, result)
