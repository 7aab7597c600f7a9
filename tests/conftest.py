"""Shared fixtures: the tiny synthetic workflow run that the workflow and report tests read."""

import hashlib
import os
import secrets
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]


def _base_seed() -> int:
    """The session's base seed: TRACKUQ_TEST_SEED (an integer, or "random" for a fresh one each
    session, printed in the header), 0 by default so that a run of the suite is reproducible."""
    raw = os.environ.get("TRACKUQ_TEST_SEED", "0")
    if raw == "random":
        return secrets.randbits(31)
    try:
        return int(raw)
    except ValueError:
        raise pytest.UsageError(
            f"TRACKUQ_TEST_SEED={raw!r}: expected an integer or 'random'") from None


BASE_SEED = 0


def pytest_configure(config):
    # read here, not at import, so that a bad value is a usage error without a traceback
    global BASE_SEED
    BASE_SEED = _base_seed()
    # pytest-xdist's workers start after this and inherit it: one seed for the whole session
    os.environ["TRACKUQ_TEST_SEED"] = str(BASE_SEED)


def pytest_report_header(config):
    return f"trackuq test seed: {BASE_SEED} (TRACKUQ_TEST_SEED=<integer>|random to change it)"


@pytest.fixture
def seed(request) -> int:
    """This test's seed (< 2**31): the session's base seed hashed with the test's id, so every
    test and every parameter set draws an independent stream, and a failure names its seed."""
    nodeid = request.node.nodeid
    group = request.node.get_closest_marker("xdist_group")
    if group is not None:    # pytest-xdist's loadgroup appends "@<group>": the same seed either way
        nodeid = nodeid.removesuffix(f"@{group.args[0]}")
    digest_ = hashlib.sha256(f"{BASE_SEED}:{nodeid}".encode()).digest()
    return int.from_bytes(digest_[:4], "little") >> 1

TINY = {
    "targets": ["S0003", "S0008"],
    "seed": 7,
    "synthetic": {
        "n_stretches": 12,
        "stretch_length_m": 100.0,
        "n_inspections": 3,
        "envelope_length_m": 300.0,
    },
    # the global model reads inspections 0 and 1: a bad record at tau 2 leaves it unchanged, so a
    # run with one (the cluster test's --keep-going step) is comparable with this one bitwise
    "global_model": {"energy_fraction": 0.99, "max_tau": 1},
    "delta": {"n_coarse": 400, "n_refined": 1000, "coarse_step": 0.2,
              "refined_step": 0.1, "refined_half_width": 0.2},
    # adaptive: looks after 2 and 4 realizations (cap 4)
    "local_model": {"n_realizations": 4, "chunk_size": 2, "adaptive": True,
                    "min_realizations": 2},
    # three run speeds (270, 295, 320 km/h): a train model is built per design and speed
    "campaign": {"chunk_size": 22, "synthetic": {"scale": 0.0, "min_runs_per_class": 11,
                                                 "speed_step_kmh": 25.0}},
    "output_noise": {"n_samples": 2000, "n_samples_search": 1000, "ng_range": [8, 9],
                     "p_range": [1, 2], "min_pairs": 10, "random_trials": 2, "local_trials": 2,
                     "max_iter": 10, "polish_iter": 2},
    "evolution": {"n_draws": 50},
    "figure9_taus": [0, 2],
    # the nonlinear stability runs and the step convergence are tests/test_characteristics.py's
    "vehicle": {"characterisation": "linear"},
}


def snakemake(workdir, *args, check=True, config="tiny.yaml"):
    cmd = [sys.executable, "-m", "snakemake", "--cores", "2"]
    if config:
        cmd += ["--configfile", config]
    cmd += list(args)
    proc = subprocess.run(cmd, cwd=workdir, capture_output=True, text=True, timeout=2400)
    if check and proc.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} "
                             f"failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-6000:]}")
    return proc


def copy_project(dest: Path, config: dict) -> Path:
    dest.mkdir(parents=True, exist_ok=True)
    shutil.copy(ROOT / "Snakefile", dest / "Snakefile")
    ignore = shutil.ignore_patterns("__pycache__")
    for folder in ("workflow", "config", "profiles"):
        shutil.copytree(ROOT / folder, dest / folder, ignore=ignore)
    (dest / "tiny.yaml").write_text(yaml.safe_dump(config))
    return dest


def planned_jobs(workdir, *args, config="tiny.yaml") -> pd.DataFrame:
    """Jobs a dry run would execute: rule, wildcards, number of input files and priority of
    each (from --summary-free output)."""
    out = snakemake(workdir, "-n", *args, config=config)
    text = out.stdout + out.stderr
    rows, rule = [], None
    for line in text.splitlines():
        line = line.strip()
        kind = line.split(" ", 1)[0]
        if kind in ("rule", "localrule", "checkpoint", "localcheckpoint") and line.endswith(":"):
            rule = line[len(kind) + 1:-1]
            rows.append({"rule": rule, "wildcards": "", "n_inputs": 0, "priority": 0})
        elif line.startswith("wildcards:") and rows:
            rows[-1]["wildcards"] = line[len("wildcards:"):].strip()
        elif line.startswith("input:") and rows:
            rows[-1]["n_inputs"] = len(line[len("input:"):].split(", "))
        elif line.startswith("priority:") and rows:  # "highest" for --prioritize targets
            value = line[len("priority:"):].strip()
            rows[-1]["priority"] = float("inf") if value == "highest" else int(value)
    return pd.DataFrame(rows, columns=["rule", "wildcards", "n_inputs", "priority"])


def spoil(path: Path) -> str:
    """Replace one vertical_mm value by text; return the original file."""
    saved = path.read_text()
    rows = saved.splitlines()
    cells = rows[20].split(",")
    cells[2] = "oops"  # vertical_mm
    rows[20] = ",".join(cells)
    path.write_text("\n".join(rows) + "\n")
    return saved


#: the results folder of the embedded synthetic line (results/<data set>)
RESULTS = "results/synthetic"


def result_files(workdir) -> dict[str, Path]:
    """Every result file of a run of the synthetic line but its logs and timings
    (path relative to the results folder -> path)."""
    res = Path(workdir) / RESULTS
    return {str(p.relative_to(res)): p for p in sorted(res.rglob("*"))
            if p.is_file() and p.relative_to(res).parts[0] not in ("logs", "benchmarks")}


def digest(workdir) -> dict[str, str]:
    """SHA-256 of every result file (relative path -> hex digest)."""
    return {k: hashlib.sha256(p.read_bytes()).hexdigest() for k, p in result_files(workdir).items()}


@pytest.fixture(scope="session")
def _tiny(tmp_path_factory, slurm_background):
    # slurm_background: the cluster tests' run through SLURM goes on beside this one
    work = copy_project(tmp_path_factory.mktemp("tiny"), TINY)
    snakemake(work)
    # taken before any test adds to the folder (the report, screenshots, other data sets)
    return work, digest(work)


@pytest.fixture(scope="session")
def tiny_run(_tiny):
    """The tiny line run end to end once per session (a project folder)."""
    return _tiny[0]


@pytest.fixture(scope="session")
def tiny_digest(_tiny):
    """The uninterrupted tiny run's result files as it left them: the bitwise reference of the
    stopped-and-resumed run."""
    return _tiny[1]


@pytest.fixture(scope="session")
def tiny_report(tiny_run):
    """The Snakemake report of the tiny run (made once; read by the report and browser tests)."""
    proc = snakemake(tiny_run, "--report", f"{RESULTS}/report.html")
    return tiny_run / RESULTS / "report.html", proc


#: Module fixtures that take minutes to make: every test using one is slow (module -> fixture).
SLOW_FIXTURES = {"test_output_noise": "model"}

#: Test modules that read the tiny line's run (``tiny_run``) or run it through SLURM: one group,
#: so that with pytest-xdist they share one worker and the run is made once.
TINY_LINE_MODULES = ("test_workflow", "test_report_browser", "test_cluster")


@pytest.hookimpl(tryfirst=True)   # before pytest-xdist's hook reads the groups
def pytest_collection_modifyitems(config, items):
    """The cluster tests last: their SLURM run starts beside the tiny line's local run
    (``slurm_background``), so they wait for it at the end rather than at once. Each test module
    is one pytest-xdist group (``--dist loadgroup``): its module fixtures are made once, on one
    worker; the modules of the tiny line are a single group. Workflow and cluster tests are
    marked slow, so that ``-m "not slow"`` is the fast loop."""
    items.sort(key=lambda item: item.get_closest_marker("cluster") is not None)
    for item in items:
        module = Path(str(item.path)).stem
        if (item.get_closest_marker("workflow") or item.get_closest_marker("cluster")
                or SLOW_FIXTURES.get(module) in getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.slow)   # -m "not slow" is the fast loop
        item.add_marker(pytest.mark.xdist_group("tiny_line" if module in TINY_LINE_MODULES
                                                else module))


@pytest.fixture(scope="session")
def slurm_background(request, tmp_path_factory):
    """The cluster tests' SLURM run (tests/cluster_run.py), started with the tiny line's local
    run (or with the first cluster test) when a cluster test is collected and a cluster takes
    jobs; None otherwise (the cluster tests then skip with the reason). Stopped, its SLURM jobs
    cancelled, if the session ends first."""
    import cluster_run

    wanted = any(item.get_closest_marker("cluster") for item in request.session.items)
    if not wanted or cluster_run.cluster_unavailable():
        yield None
        return
    background = cluster_run.start(tmp_path_factory)
    yield background
    if background.is_alive():
        background.abort()
