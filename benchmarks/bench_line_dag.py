"""CPU time and job count of the DAG of the embedded synthetic line (a dry run), per line size.

    python benchmarks/bench_line_dag.py [--stretches 16,50,200] [--print-jobs]

Each size runs ``snakemake -n --quiet rules`` on a copy of the project (Snakefile, workflow/,
config/, profiles/) with the default configuration and ``targets: all`` on a line of that many
stretches (13 inspections, the adaptive sampling at its first look); ``--print-jobs`` drops
``--quiet rules`` (the dry run then describes every job). Prints CPU-s (user + sys of
Snakemake's process), peak RSS, and the job count per rule.
"""

from __future__ import annotations

import argparse
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]


def copy_project(dest: Path, config: dict) -> Path:
    """The project's workflow in ``dest`` (an existing copy is refreshed), ``config`` as
    bench.yaml."""
    shutil.copy(ROOT / "Snakefile", dest / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__")
    for folder in ("workflow", "config", "profiles"):
        shutil.copytree(ROOT / folder, dest / folder, ignore=ignore, dirs_exist_ok=True)
    (dest / "bench.yaml").write_text(yaml.safe_dump(config))
    return dest


def job_stats(text: str) -> dict[str, int]:
    block = text.split("Job stats:", 1)[1]
    return {m.group(1): int(m.group(2))
            for m in re.finditer(r"^(\w+)\s+(\d+)\s*$", block, flags=re.M)}


def dry_run(n_stretches: int, print_jobs: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="line_dag_") as tmp:
        work = copy_project(Path(tmp), {"targets": "all",
                                        "synthetic": {"n_stretches": n_stretches}})
        cmd = [sys.executable, "-m", "snakemake", "-n", "--configfile", "bench.yaml"]
        if not print_jobs:
            cmd[4:4] = ["--quiet", "rules"]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(proc.stderr[-3000:])
    return {"stats": job_stats(proc.stdout + proc.stderr), "wall": wall,
            "user": after.ru_utime - before.ru_utime, "sys": after.ru_stime - before.ru_stime,
            "rss_mb": after.ru_maxrss / 1024}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stretches", default="16,50,200",
                        help="line sizes, comma-separated (default 16,50,200)")
    parser.add_argument("--print-jobs", action="store_true",
                        help="let the dry run describe every job (no --quiet rules)")
    args = parser.parse_args()
    for n in (int(v) for v in args.stretches.split(",")):
        r = dry_run(n, args.print_jobs)
        stats = r["stats"]
        print(f"{n} stretches: {stats['total']} jobs, {r['user']:.1f} CPU-s user + "
              f"{r['sys']:.1f} sys, {r['wall']:.1f} s wall, peak RSS {r['rss_mb']:.0f} MB")
        per_rule = ", ".join(f"{k} {v}" for k, v in stats.items() if k != "total")
        print(f"  {per_rule}")


if __name__ == "__main__":
    main()
