"""The fast linear train model of one curvature class: its frequency-response functions,
identified from the nonlinear train on the class's identification track at the run speed
(trackuq.dynamics.linear_model.identify), on the global model's grid."""
from trackuq.data import measurements
from trackuq.dynamics import linear_model, monte_carlo
from trackuq.track_model import global_model
from trackuq.vehicle import load_vehicle
from trackuq.workflow import run_logged

with run_logged(snakemake) as log:
    cls = snakemake.wildcards.cls
    model = global_model.GlobalModel.load(snakemake.input.model)
    stretches = measurements.read_stretches(snakemake.input.stretches)
    row = stretches[stretches["curvature_class"] == cls].iloc[0]
    design = monte_carlo.track_design(row, model.length_m)
    frf = linear_model.identify(
        load_vehicle(snakemake.input.vehicle, **snakemake.params.line), design,
        snakemake.params.speed_kmh, step_m=model.step_m,
        min_wavelength_m=snakemake.params.min_wavelength_m, seed=snakemake.params.seed, log=log)
    frf.save(snakemake.output[0])
    log.info("%s: FRFs of %d channels identified on %s in %.1f CPU-s", cls, len(frf.outputs),
             frf.design, frf.cpu_s)
