"""Screening against the full model on one line: two results folders of the same
configuration, one run with ``screening.enabled`` and one without (the full model on every
stretch-inspection), compared inspection by inspection.

    python benchmarks/bench_screening_line.py --screened DIR --full DIR

Prints: the stretch-inspections screened, whether each screened one's decisions (every
indicator and "any", from sampling.json) equal the full run's, the ranking's status per
stretch in both, how many of the full model's realizations of the screened inspections lie
outside the margin's bracket around the fast model's, and the CPU-s (Snakemake's benchmark
files): the full model's train chunks the screened inspections did not need, against the
screening's own jobs (identification, margin, screening checkpoints).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd

LABELS = [f"c{j}" for j in range(1, 10)]


def cpu(folder: Path, rule: str, pattern: str = "*.tsv") -> float:
    files = sorted((folder / "benchmarks" / rule).glob(pattern))
    return float(sum(pd.read_csv(f, sep="\t")["cpu_time"].sum() for f in files))


def decisions(path: Path) -> dict:
    rec = json.loads(path.read_text())
    return rec, {lab: d["decision"] for lab, d in rec.get("decisions", {}).items()}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--screened", type=Path, required=True)
    ap.add_argument("--full", type=Path, required=True)
    args = ap.parse_args()
    a, b = args.screened, args.full
    rows, outside, pairs = [], 0, 0
    ratios = []
    for folder in sorted((a / "stretches").glob("*/tau_*")):
        sid, tau = folder.parts[-2], int(folder.parts[-1].split("_")[1])
        path = folder / "sampling.json"
        if not path.is_file():  # the screened run stopped after its screening checkpoints
            path = folder / "screening" / "screening.json"
            if not path.is_file() or not json.loads(path.read_text())["screened"]:
                continue
        rec_a, dec_a = decisions(path)
        other = b / "stretches" / sid / f"tau_{tau}" / "sampling.json"
        if not other.is_file():  # the full run stopped before this inspection
            continue
        rec_b, dec_b = decisions(other)
        screened = rec_a.get("reason") == "screened"
        rows.append({"stretch_id": sid, "tau": tau, "screened": screened,
                     "n_screened": rec_a["n_realizations"], "n_full": rec_b["n_realizations"],
                     "agree": dec_a == dec_b,
                     "any_screened": dec_a.get("any"), "any_full": dec_b.get("any")})
        if screened:
            fast = pd.read_csv(folder / "screening" / "c_sim_fast.csv").iloc[
                : rec_a["n_realizations"]]
            full = pd.read_csv(b / "stretches" / sid / f"tau_{tau}" / "c_sim.csv")
            n = min(len(fast), len(full))
            c_fast, c_full = (t[LABELS].to_numpy(float)[:n] for t in (fast, full))
            m = rec_a["margin"]
            e = np.log(c_full / c_fast)  # fast is bias-corrected: e + bias is the raw error
            raw = e + np.asarray(m["bias"])
            ok = np.isfinite(raw).all(axis=1)
            bad = ((raw < -np.asarray(m["low"])) | (raw > np.asarray(m["high"])))[ok]
            outside += int(bad.any(axis=1).sum())
            pairs += int(ok.sum())
            ratios.append(np.exp(e[ok]))
    table = pd.DataFrame(rows)
    pd.set_option("display.width", 160)
    print(table.to_string(index=False))
    scr = table[table["screened"]]
    print(f"\nstretch-inspections compared: {len(table)}, screened {len(scr)}, screened "
          f"decisions equal to the full run's: {int(scr['agree'].sum())} of {len(scr)}; all "
          f"inspections agreeing: {int(table['agree'].sum())} of {len(table)}")
    if ratios:
        r = np.vstack(ratios)
        print(f"full / fast (bias-corrected) C over the screened inspections' {len(r)} "
              f"realizations, per indicator: median "
              + ", ".join(f"{v:.3f}" for v in np.median(r, axis=0)) + "; min "
              + ", ".join(f"{v:.2f}" for v in r.min(axis=0)) + "; max "
              + ", ".join(f"{v:.2f}" for v in r.max(axis=0)))
        print(f"realizations with an error outside the margin: {outside} of {pairs}")
    for name, folder in (("screened", a), ("full", b)):
        if not (folder / "maintenance_ranking.csv").is_file():
            print(f"ranking ({name}): not made")
            continue
        rank = pd.read_csv(folder / "maintenance_ranking.csv")
        print(f"ranking ({name}): " + ", ".join(
            f"{r.stretch_id} {r.status}" for r in rank.itertuples()))
    saved = 0.0
    for r in scr.itertuples():  # the full run's chunks of the inspections the other screened
        saved += cpu(b, "run_vehicle", f"{r.stretch_id}_tau{r.tau}_chunk*.tsv")
    own = {rule: cpu(a, rule) for rule in ("identify_fast_model", "measure_screening_margin",
                                           "screen_inspection")}
    chunks_a, chunks_b = cpu(a, "run_vehicle"), cpu(b, "run_vehicle")
    print(f"\nCPU-s of the train chunks: screened run {chunks_a:.0f}, full run {chunks_b:.0f}; "
          f"chunks the screened inspections did not need {saved:.0f}")
    print("CPU-s of the screening's jobs: " + ", ".join(f"{k} {v:.0f}" for k, v in own.items())
          + f" (total {sum(own.values()):.0f}); net saving {saved - sum(own.values()):.0f}")


if __name__ == "__main__":
    main()
