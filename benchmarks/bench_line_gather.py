"""Peak RSS and CPU time of the jobs that gather every target of a whole line (the ranking, the
line view, the summary page, the answer page) at the line's full size.

    python benchmarks/bench_line_gather.py [--stretches 200] [--keep DIR]

On a copy of the project: the embedded synthetic line of ``--stretches`` stretches (13
inspections) runs one target (S0007) whole with the cheapest settings (2 realizations per
inspection, no output noise, the train's linear characterisation); that stretch's results are
then copied to every other stretch (its id replaced in the files), so that every stretch of the
line has the files of a finished run, and Snakemake reruns only the four gathering rules with
``targets: all``. Their sizes depend on the number of stretches and inspections, not on the
stretches' numbers. Prints each of the four jobs' wall time, CPU time and peak RSS from its
benchmark file, and the dry run's and the run's CPU time.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import yaml
from bench_line_dag import copy_project

SOURCE = "S0007"
GATHER = ("rank_stretches", "plot_line_view", "summarise_run", "report_answer")
RUN = {
    "targets": [SOURCE],
    "results_dir": "results/line",
    "delta": {"n_coarse": 400, "n_refined": 1000, "coarse_step": 0.2, "refined_step": 0.1,
              "refined_half_width": 0.2},
    "local_model": {"n_realizations": 2, "chunk_size": 2, "adaptive": False,
                    "min_realizations": 2},
    "output_noise_model": "none",
    "vehicle": {"characterisation": "linear"},
    "evolution": {"n_draws": 50},
}


def snakemake(work: Path, config: str, *args: str) -> tuple[float, float]:
    """Run Snakemake in ``work``; (wall s, CPU-s of its process tree)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "--configfile",
                           config, *args], cwd=work, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(proc.stdout[-2000:] + proc.stderr[-4000:])
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def replicate(stretches_dir: Path, ids: list[str]) -> None:
    """Copy the source stretch's folder to every other id, the id replaced in text files."""
    src = stretches_dir / SOURCE
    pattern = re.compile(rf"\b{SOURCE}\b")
    for sid in ids:
        if sid == SOURCE:
            continue
        dest = stretches_dir / sid
        for path in src.rglob("*"):
            if path.is_dir():
                continue
            target = dest / path.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            if path.suffix in (".csv", ".json"):
                target.write_text(pattern.sub(sid, path.read_text()))
                stat = path.stat()  # the source's time stamps: every file keeps its place in
                os.utime(target, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # the run's order
            else:
                shutil.copy2(path, target)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--stretches", type=int, default=200)
    ap.add_argument("--keep", type=Path, help="work in this folder and keep it")
    args = ap.parse_args()
    if args.stretches <= int(SOURCE[1:]):
        ap.error(f"--stretches {args.stretches}: the line must hold {SOURCE}, the stretch run "
                 f"whole (at least {int(SOURCE[1:]) + 1} stretches)")
    work = args.keep or Path(tempfile.mkdtemp(prefix="line_gather_"))
    work.mkdir(parents=True, exist_ok=True)
    run = {**RUN, "synthetic": {"n_stretches": args.stretches}}
    copy_project(work, run)  # bench.yaml: the one target
    (work / "all.yaml").write_text(yaml.safe_dump({**run, "targets": "all"}))
    wall, cpu = snakemake(work, "bench.yaml")
    print(f"one target ({SOURCE}) whole: {wall:.0f} s wall, {cpu:.0f} CPU-s")
    res = work / RUN["results_dir"]
    ids = pd.read_csv(res / "synthetic_line/stretches.csv")["stretch_id"].astype(str).tolist()
    replicate(res / "stretches", ids)
    # the copies keep their time stamps: only the forced rule runs. One rule per call: forced
    # together under --until, Snakemake 9 stops with "Out of jobs ready to be started"
    for rule in GATHER:
        wall, cpu = snakemake(work, "all.yaml", "--rerun-triggers", "mtime", "--forcerun", rule,
                              "--until", rule)
        print(f"{len(ids)} stretches, {rule} (the DAG included): {wall:.0f} s wall, "
              f"{cpu:.0f} CPU-s")
    print()
    print(f"{'rule':16s} {'wall s':>7s} {'CPU-s':>6s} {'peak RSS MB':>12s}")
    for rule in GATHER:
        t = pd.read_csv(res / "benchmarks" / f"{rule}.tsv", sep="\t").iloc[-1]
        print(f"{rule:16s} {t['s']:7.1f} {t['cpu_time']:6.1f} {t['max_rss']:12.0f}")
    if not args.keep:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
