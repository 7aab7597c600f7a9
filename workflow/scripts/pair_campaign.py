"""Pairs (c_exp, c_sim) of the campaign runs of one curvature class, in the layout of
`trackuq identify-noise`."""
from pathlib import Path

import pandas as pd

from trackuq.data import campaign, measurements
from trackuq.errors import DataError
from trackuq.io import write_csv
from trackuq.workflow import run_logged

with run_logged(snakemake) as log:
    cls = snakemake.wildcards.cls
    stretches = measurements.read_stretches(snakemake.input.stretches)
    # the data folder of the declared runs.csv (DATA_DIR/campaign/runs.csv)
    runs = campaign.read_campaign(Path(snakemake.input.runs).parent.parent, stretches)
    runs = runs[runs["curvature_class"] == cls]
    sims = [pd.read_csv(p, keep_default_na=False, na_values=["nan", "NaN"])
            for p in snakemake.input.simulated]
    if not any(len(s) for s in sims):
        raise DataError(f"{snakemake.input.runs}: none of the {len(runs)} campaign runs of class "
                        f"{cls} was simulated (the chunks {', '.join(snakemake.input.simulated)} "
                        f"are empty); expected the runs the workflow planned from this file")
    sim = pd.concat([s for s in sims if len(s)], ignore_index=True)
    pairs = campaign.pairs_table(runs, sim)
    log.info("%s: %d pairs of %d runs; status of the simulated runs: %s", cls, len(pairs),
             len(runs), sim["status"].value_counts().to_dict())
    write_csv(snakemake.output.runs, sim, float_format="%.8g")
    campaign.write_pairs(snakemake.output.pairs, pairs)
