"""Cluster job sizes from the measured costs of a finished run (its `results/benchmarks/`).

For each timed rule: jobs, wall time, CPU time and peak RSS (Snakemake's `benchmark:` files);
for the chunked rules (vehicle chunks, reference-train and campaign chunks) the CPU-s per
realization or run, summed from the job's log (each run's process time and its share of the
model builds: exact under any load, where the benchmark's wall time is not). Then the sizes of
one job with the chunks of the cluster configuration (config/config.yaml +
config/cluster.yaml), and the `set-resources` of profiles/slurm/config.yaml next to what the
measurement asks for:
  runtime = 3 x the predicted time (chunked: size x CPU-s per run + the job's start-up; other
            rules: the measured wall time), at least 5 min (the profile doubles it on a retry),
  mem_mb  = 2 x the script's peak RSS + the two Snakemake processes of a SLURM job step
            (280 MB each, measured with ps), rounded up to 500 MB.
A rule whose sizes grow with a cluster setting (identify_output_noise with
output_noise.n_samples) is scaled linearly from the measured run: an estimate, marked so.

    python benchmarks/bench_job_sizes.py [--results results] [--run-config config/config.yaml]
"""

from __future__ import annotations

import argparse
import math
import re
from pathlib import Path

import pandas as pd
import yaml

ROOT = Path(__file__).resolve().parents[1]
#: Chunked rules: rule -> (config section of the chunk size, what a chunk holds)
CHUNKED = {
    "run_vehicle": ("local_model", "realization"),
    "run_reference_train": ("campaign", "run"),
    "simulate_campaign": ("campaign", "run"),
}
#: "realization 3: ok  (2.71 CPU-s; steps [0.0025] s, events: none)" in the job's log
REALIZATION = re.compile(r"realization \d+: \S+\s+\(([\d.]+) CPU-s[;)]")
BUILD = re.compile(r"model built in ([\d.]+) CPU-s")
RUNTIME_MARGIN, MIN_RUNTIME_MIN, MEM_MARGIN = 3.0, 5, 2.0
#: Per SLURM job: interpreter, imports and two Snakemake starts (CPU-s, bench_paper_scale.py)
#: and the memory of the two job-step Snakemake processes (MB, ps RSS on these machines).
JOB_START_S, JOBSTEP_MB = 10.0, 560.0


def merged(*paths) -> dict:
    cfg: dict = {}
    for p in paths:
        for k, v in (yaml.safe_load(Path(p).read_text()) or {}).items():
            cfg[k] = {**cfg[k], **v} if isinstance(v, dict) and isinstance(cfg.get(k), dict) else v
    return cfg


def measured(results: Path) -> pd.DataFrame:
    rows = []
    for tsv in sorted((results / "benchmarks").rglob("*.tsv")):
        nested = tsv.parent.name != "benchmarks"
        rule = tsv.parent.name if nested else tsv.stem
        t = pd.read_csv(tsv, sep="\t").iloc[-1]
        n, cpu = 1, float(t["cpu_time"])
        if rule in CHUNKED:
            log = results / "logs" / rule / f"{tsv.stem}.log"
            text = log.read_text() if log.is_file() else ""
            runs = [float(x) for x in REALIZATION.findall(text)]
            n, cpu = len(runs), sum(runs) + sum(float(x) for x in BUILD.findall(text))
        rows.append({"rule": rule, "job": tsv.stem, "n": n, "wall_s": float(t["s"]),
                     "cpu_s": cpu, "rss_mb": float(t["max_rss"])})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--results", type=Path, default=ROOT / "results")
    ap.add_argument("--run-config", nargs="+", default=[ROOT / "config/config.yaml"],
                    help="config file(s) of the measured run")
    ap.add_argument("--profile", type=Path, default=ROOT / "profiles/slurm/config.yaml")
    args = ap.parse_args()
    runs = measured(args.results)
    if runs.empty:
        raise SystemExit(f"{args.results}/benchmarks: no benchmark files (run the workflow first)")
    run_cfg = merged(*args.run_config)
    profile = yaml.safe_load(args.profile.read_text())
    cluster = merged(*[ROOT / c for c in profile["configfiles"]])
    set_res = profile.get("set-resources", {})
    default = profile.get("default-resources", {})
    print(f"measured: {args.results}/benchmarks ({len(runs)} timed jobs)\n")
    print(f"{'rule':24s} {'jobs':>4s} {'per job':>12s} {'wall s':>14s} {'CPU s':>10s} "
          f"{'RSS MB':>7s} | {'cluster job':>12s} {'needs min':>9s} {'MB':>6s} | "
          f"{'profile min':>11s} {'MB':>6s}")
    for rule, g in runs.groupby("rule", sort=False):
        if rule in CHUNKED:
            g = g[g["n"] > 0]
            if g.empty:
                raise SystemExit(f"{rule}: no run's CPU time in its logs ({REALIZATION.pattern})")
            per_cpu = g["cpu_s"].sum() / g["n"].sum()
            size = cluster[CHUNKED[rule][0]]["chunk_size"]
            job_wall = per_cpu * size + JOB_START_S
            per = f"{CHUNKED[rule][1]}"
            wall = f"{g['wall_s'].median():.0f}-{g['wall_s'].max():.0f}"
            cpu = f"{per_cpu:.2f}/{per[:3]}"
            note = f"{size} {per}s"
        else:
            job_wall = g["wall_s"].max()
            wall = f"{g['wall_s'].median():.1f}-{g['wall_s'].max():.1f}"
            cpu = f"{g['cpu_s'].mean():.1f}"
            note = "same size"
            if rule == "identify_output_noise":
                scale = cluster["output_noise"]["n_samples"] / run_cfg["output_noise"]["n_samples"]
                job_wall *= scale
                note = f"x{scale:g} (est.)"
        need_min = max(MIN_RUNTIME_MIN, math.ceil(RUNTIME_MARGIN * job_wall / 60.0))
        need_mb = int(500 * math.ceil((MEM_MARGIN * g["rss_mb"].max() + JOBSTEP_MB) / 500.0))
        have = set_res.get(rule, {})
        have_rt = str(have.get("runtime", "rule"))
        have_mb = str(have.get("mem_mb", "rule"))
        print(f"{rule:24s} {len(g):4d} "
              f"{('x ' + str(int(g['n'].mean()))) if rule in CHUNKED else '':>12s}"
              f" {wall:>14s} {cpu:>10s} {g['rss_mb'].max():7.0f} | {note:>12s} {need_min:9d} "
              f"{need_mb:6d} | {have_rt:>11s} {have_mb:>6s}")
    print(f"\nprofile defaults: runtime {default.get('runtime')} min, mem_mb "
          f"{default.get('mem_mb')}; 'rule': the rule file's own value")


if __name__ == "__main__":
    main()
