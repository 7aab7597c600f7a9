"""The workflow on a real SLURM scheduler, and the size of the cluster DAG.

`cluster` tests need a running SLURM cluster (`scripts/local-slurm.sh start` as root: slurmctld,
slurmd and munge on this host); without one they are skipped with the reason. They run the tiny
line end to end through `snakemake --profile profiles/slurm` (the executor plugin submits every
job with sbatch) in three steps (write the line, spoil one record of a target and run under
--keep-going, restore it and rerun the same command) and check that every job went through the
scheduler, that the results equal the session's uninterrupted local run of the same
configuration (`tiny_run`) bitwise, both what the --keep-going step made and the final files,
that a job cancelled with scancel is submitted again within the run, and that the spoilt record
fails only its own stretch's jobs.
"""

import os
import re
import resource
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from conftest import RESULTS, TINY, copy_project, digest, planned_jobs

from trackuq import synthetic, synthetic_campaign

ROOT = Path(__file__).resolve().parents[1]
LOCAL_SLURM = ROOT / "scripts" / "local-slurm.sh"

#: Settings for the single-node test cluster only: no account database, and a short first
#: status check (the jobs last seconds, not the minutes the profile is sized for).
SLURM_ARGS = [
    "--profile", "profiles/slurm", "--configfile", "tiny.yaml",
    "--slurm-no-account", "--slurm-init-seconds-before-status-checks", "3",
    "--slurm-keep-successful-logs",
]

SUBMITTED = re.compile(r"^Job (\S+) has been submitted with SLURM jobid (\d+) \(log: (\S+)\)\.$",
                       re.M)


def cluster_unavailable() -> str | None:
    """Why no SLURM cluster can take jobs here, or None when one can."""
    reason = os.environ.get("TRACKUQ_CLUSTER_UNAVAILABLE")
    if reason:
        return reason
    if shutil.which("sbatch") is None or shutil.which("squeue") is None:
        return "SLURM is not installed (as root: scripts/local-slurm.sh start)"
    out = subprocess.run(["sinfo", "--noheader", "--format=%T"], capture_output=True, text=True,
                         timeout=30)
    states = out.stdout.split()
    if out.returncode != 0 or not any(s.startswith(("idle", "mixed", "alloc")) for s in states):
        return (f"no SLURM node takes jobs (sinfo: {(out.stdout + out.stderr).strip()[:200]!r}); "
                "as root: scripts/local-slurm.sh start")
    return None


@pytest.fixture(scope="module")
def slurm():
    reason = cluster_unavailable()
    if reason:
        pytest.skip(f"SLURM cluster not available: {reason}")


def run(workdir, *args, timeout=1500):
    cmd = [sys.executable, "-m", "snakemake", *args]
    return subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, timeout=timeout)


def squeue_jobs() -> pd.DataFrame:
    out = subprocess.run(["squeue", "--states=all", "--noheader", "--format=%i|%j|%k|%T"],
                         capture_output=True, text=True, check=True).stdout
    rows = [line.split("|", 3) for line in out.splitlines() if line.strip()]
    return pd.DataFrame(rows, columns=["slurm_id", "name", "comment", "state"])


class Canceller(threading.Thread):
    """Cancel (scancel) the first vehicle chunk job of a run once it has run for a while; only
    jobs submitted from ``workdir`` (the cluster may run other users' jobs)."""

    def __init__(self, workdir: Path, after_s: float = 4.0):
        super().__init__(daemon=True)
        self.workdir = str(Path(workdir).resolve())
        self.after_s, self.cancelled, self.stop = after_s, None, threading.Event()

    @staticmethod
    def state_of(slurm_id: str, wait_s: float = 60.0) -> str:
        """The job's state once the controller has cancelled it (or the last one seen)."""
        t0, state = time.time(), ""
        while time.time() - t0 < wait_s:
            state = subprocess.run(["squeue", "--noheader", "--states=all", "--format=%T",
                                    "--jobs", slurm_id], capture_output=True, text=True).stdout.strip()
            if state == "CANCELLED":
                break
            time.sleep(1.0)
        return state

    def run(self):
        seen = {}
        while not self.stop.is_set() and self.cancelled is None:
            out = subprocess.run(["squeue", "--noheader", "--states=RUNNING",
                                  "--format=%i|%Z|%k"], capture_output=True, text=True).stdout
            for line in out.splitlines():
                slurm_id, workdir, comment = line.strip().split("|", 2)
                if workdir.rstrip("/") != self.workdir:
                    continue
                if "chunk" not in comment and "run_vehicle" not in comment:
                    continue
                seen.setdefault(slurm_id, time.time())
                if time.time() - seen[slurm_id] >= self.after_s:
                    subprocess.run(["scancel", slurm_id], check=True)
                    self.cancelled = (slurm_id, comment, self.state_of(slurm_id))
                    break
            self.stop.wait(1.0)


def bad_record(config) -> tuple[str, int]:
    """A target stretch and inspection that neither the global model (inspections up to
    global_model.max_tau) nor a synthetic campaign run reads: a bad record there fails only that
    stretch's jobs, and what the others make is the uninterrupted run's."""
    line = synthetic.SyntheticLineSettings.from_config({"seed": config["seed"], **config["synthetic"]})
    camp = synthetic_campaign.SyntheticCampaignSettings.from_config(
        {"seed": config["seed"], **config["campaign"]["synthetic"]})
    used = set(zip(*synthetic_campaign.plan_synthetic_campaign(line, camp)[["stretch_id", "tau"]]
                   .to_numpy().T))
    return next((sid, tau) for sid in reversed(config["targets"])
                for tau in range(config["global_model"]["max_tau"] + 1,
                                 config["synthetic"]["n_inspections"]) if (sid, tau) not in used)


def spoil(path: Path) -> str:
    """Replace one vertical_mm value by text; return the original file."""
    saved = path.read_text()
    rows = saved.splitlines()
    cells = rows[20].split(",")
    cells[2] = "oops"  # vertical_mm
    rows[20] = ",".join(cells)
    path.write_text("\n".join(rows) + "\n")
    return saved


def three_steps(work: Path, args: list[str], during=None) -> dict:
    """The same sequence on either executor: (1) write the line, (2) spoil one record of a
    target and run everything under --keep-going, (3) restore the record and rerun the same
    command. ``during``: a thread running alongside step 2."""
    sid, tau = bad_record(TINY)
    out = {"record": (sid, tau)}
    # targets first: `--configfile` takes every file name that follows it
    first = run(work, f"{RESULTS}/synthetic_line/stretches.csv", *args)
    assert first.returncode == 0, first.stderr[-4000:]
    record = work / f"{RESULTS}/synthetic_line/measurements/{sid}/tau_{tau}.csv"
    saved = spoil(record)
    if during is not None:
        during.start()
    try:
        out["keep_going"] = run(work, "--keep-going", *args)
    finally:
        if during is not None:
            during.stop.set()
            during.join(timeout=30)
    out["after_keep_going"] = digest(work)
    out["missing_log"] = (work / f"{RESULTS}/logs/project_measurement/{sid}_tau{tau}.log").read_text()
    record.write_text(saved)
    out["resumed"] = run(work, *args)
    out["final"] = digest(work)
    for step in ("keep_going", "resumed"):
        (work / f"{step}.out").write_text(out[step].stdout + out[step].stderr)
    return out


@pytest.fixture(scope="module")
def slurm_run(slurm, tmp_path_factory):
    """The same through the SLURM profile; one running vehicle job is cancelled in step 2."""
    work = copy_project(tmp_path_factory.mktemp("slurm"), TINY)
    canceller = Canceller(work)
    out = three_steps(work, SLURM_ARGS, during=canceller)
    out["cancelled"] = canceller.cancelled
    out["work"] = work
    return out


def output(proc) -> str:
    return proc.stdout + proc.stderr


@pytest.mark.cluster
@pytest.mark.slow
def test_every_job_went_through_the_scheduler(slurm_run):
    for step in ("keep_going", "resumed"):
        log = output(slurm_run[step])
        submitted = SUBMITTED.findall(log)
        assert submitted, f"{step}: no job was submitted to SLURM"
        # the only job Snakemake ran itself is the target rule `all`
        local = set(re.findall(r"^localrule (\w+):$", log, re.M))
        assert local <= {"all"}, f"{step}: jobs run outside SLURM: {local}"
        ids = [int(s[1]) for s in submitted]
        assert len(set(ids)) == len(ids)
        for _, slurm_id, path in submitted:
            assert Path(path).is_file(), f"SLURM job {slurm_id}: no log {path}"
    # the jobs that finished less than MinJobAge ago are still known to the controller, under
    # the run's name: completed, or cancelled (on purpose), or failed (the spoilt record)
    log = output(slurm_run["resumed"])
    run_id = re.search(r"SLURM run ID: (\S+)", log).group(1)
    known = squeue_jobs()
    known = known[known["name"] == run_id]
    assert not known.empty, "the controller knows no job of the last run"
    assert set(known["slurm_id"].astype(int)) <= {int(s[1]) for s in SUBMITTED.findall(log)}
    assert set(known["state"]) == {"COMPLETED"}
    # every rule of the DAG ran on the cluster, at least once
    rules = set()
    for step in ("keep_going", "resumed"):
        rules |= set(re.findall(r"^\s*rule (\w+):$", output(slurm_run[step]), re.M))
    assert {"build_global_model", "search_delta_refined", "run_vehicle", "simulate_campaign",
            "identify_output_noise", "evolve_indicators", "rank_stretches",
            "summarise_run"} <= rules


@pytest.mark.cluster
@pytest.mark.slow
def test_results_equal_the_local_run_bitwise(slurm_run, tiny_digest):
    """The local reference is the session's uninterrupted run of the same configuration."""
    final, partial = slurm_run["final"], slurm_run["after_keep_going"]
    assert sorted(final) == sorted(tiny_digest), (
        sorted(set(final) ^ set(tiny_digest))[:10], "not the same files as the local run")
    different = [k for k in final if final[k] != tiny_digest[k]]
    assert not different, f"files differ from the local run: {different[:10]}"
    # what the --keep-going step made (with one record spoilt) is the local run's, bitwise;
    # which files it could not make is checked in test_bad_record_fails_only_its_stretch
    assert set(partial) < set(tiny_digest), sorted(set(partial) - set(tiny_digest))[:10]
    different = [k for k in partial if partial[k] != tiny_digest[k]]
    assert not different, f"--keep-going step: files differ from the local run: {different[:10]}"
    assert len(final) > 150
    assert slurm_run["resumed"].returncode == 0, output(slurm_run["resumed"])[-4000:]


@pytest.mark.cluster
@pytest.mark.slow
def test_cancelled_job_is_submitted_again(slurm_run):
    log = output(slurm_run["keep_going"])
    assert slurm_run["cancelled"] is not None, "no vehicle job was seen running: none cancelled"
    slurm_id, comment, state = slurm_run["cancelled"]
    assert state == "CANCELLED", f"SLURM job {slurm_id} after scancel: {state!r}"
    # Snakemake saw the job fail and submitted the same job (same Snakemake job id) again, in
    # the same run; that job's outputs are in place (compared bitwise with the local run)
    submitted = SUBMITTED.findall(log)
    job = next(j for j, s, _ in submitted if s == slurm_id)
    assert f"Trying to restart job {job}." in log, f"SLURM job {slurm_id} ({comment}) not retried"
    again = [s for j, s, _ in submitted if j == job and int(s) > int(slurm_id)]
    assert again, f"SLURM job {slurm_id} ({comment}) was not submitted again"


#: Line-level products that need every target or every record: they wait for the spoilt one.
NEEDS_EVERY_RECORD = {"maintenance_ranking.csv", "summary.html",
                      # the synthetic line's PSD figure averages every record of the line
                      "figures/synthetic_psd.png"}


@pytest.mark.cluster
@pytest.mark.slow
def test_bad_record_fails_only_its_stretch(slurm_run):
    sid, tau = slurm_run["record"]
    other = next(s for s in TINY["targets"] if s != sid)
    proc = slurm_run["keep_going"]
    assert proc.returncode != 0
    log = output(proc)
    assert re.search(rf"^Error in rule project_measurement:\n(?:    .*\n)*?    output: "
                     rf"{RESULTS}/stretches/{sid}/tau_{tau}/projection.json$", log, re.M), log[-4000:]
    assert "vertical_mm" in slurm_run["missing_log"] and f"tau_{tau}.csv" in slurm_run["missing_log"]
    # what the keep-going run could not make is the spoilt stretch's, or needs it
    missing = set(slurm_run["final"]) - set(slurm_run["after_keep_going"])
    assert f"stretches/{sid}/tau_{tau}/c_sim.csv" in missing
    assert f"stretches/{sid}/evolution/forecast.csv" in missing
    strays = {f for f in missing if not f.startswith(f"stretches/{sid}/")} - NEEDS_EVERY_RECORD
    assert not strays, f"outputs of other stretches failed with {sid}'s bad record: {strays}"
    assert NEEDS_EVERY_RECORD <= missing, NEEDS_EVERY_RECORD - missing
    # the spoilt stretch's other inspections and the other stretch went to the end
    made = set(slurm_run["after_keep_going"])
    earlier = tuple(f"stretches/{sid}/{d}tau_{t}/" for t in range(tau) for d in ("", "figures/"))
    others = {f for f in slurm_run["final"] if f.startswith(earlier)}
    assert others and others <= made, sorted(others - made)
    assert f"stretches/{sid}/delta.json" in made  # delta is identified at tau 0
    assert f"stretches/{other}/evolution/forecast.csv" in made
    # restored, the same command finished the rest
    assert "maintenance_ranking.csv" in slurm_run["final"]


@pytest.mark.workflow
def test_paper_size_dag_builds_within_a_minute(tmp_path):
    """The SLURM profile (config/cluster.yaml: 2,000 realizations per inspection in chunks of
    200, the full synthetic campaign) on one stretch of the 200-stretch line, with the paper's
    fixed number of realizations: the dry run builds the whole DAG in under a minute of CPU
    time."""
    # the paper's fixed 2,000 per inspection (config/paper.yaml), in the cluster's chunks
    work = copy_project(tmp_path, {"local_model": {"adaptive": False}})
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    jobs = planned_jobs(work, "--profile", "profiles/slurm", "--configfile", "config/config.yaml",
                        "config/cluster.yaml", "tiny.yaml", config=None)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    cluster = yaml.safe_load((ROOT / "config/cluster.yaml").read_text())
    n = cluster["local_model"]["n_realizations"]
    size = cluster["local_model"]["chunk_size"]
    vehicle = jobs[jobs["rule"] == "run_vehicle"]
    assert len(vehicle) == 13 * -(-n // size)  # one stretch, 13 inspections
    assert {"build_global_model", "simulate_campaign", "identify_output_noise"} <= set(jobs["rule"])
    assert cpu < 60.0, f"DAG of {len(jobs)} jobs took {cpu:.1f} CPU-s ({wall:.1f} s wall)"
