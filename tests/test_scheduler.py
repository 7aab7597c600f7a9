"""Snakemake's scheduler keeps one pending re-evaluation timer (trackuq.workflow).

Break: with ``keep_one_reevaluation_timer`` returning before it replaces the method (Snakemake's
own timers), the first test counted 40 passes for 40 requests and failed.
"""

import subprocess
import sys
import threading
import time

import pytest
from conftest import TINY, copy_project
from snakemake.scheduling.job_scheduler import JobScheduler

from trackuq.workflow import keep_one_reevaluation_timer


def _scheduler():
    """A scheduler with only what the timers touch: the semaphore its passes wait on."""
    sched = JobScheduler.__new__(JobScheduler)
    sched._open_jobs = threading.Semaphore(0)
    return sched


def _passes(sched) -> int:
    """The passes the timers started: waits (up to 10 s, a loaded host's timers fire late) for
    the first, then 0.3 s more for any other."""
    if not sched._open_jobs.acquire(timeout=10.0):
        return 0
    time.sleep(0.3)
    n = 1
    while sched._open_jobs.acquire(blocking=False):
        n += 1
    return n


def test_many_requests_give_one_pass_and_a_later_request_another():
    assert keep_one_reevaluation_timer()
    sched = _scheduler()
    for _ in range(40):   # one series per job ended, in Snakemake's own scheduler
        sched._schedule_reevalutation(0.05)
    assert _passes(sched) == 1
    sched._schedule_reevalutation(0.05)   # after the pass: a new timer
    assert _passes(sched) == 1


def test_an_earlier_pass_is_not_held_back_by_a_later_timer():
    assert keep_one_reevaluation_timer()
    sched = _scheduler()
    sched._schedule_reevalutation(3.0)   # e.g. the wait for queue input
    sched._schedule_reevalutation(0.05)
    start = time.monotonic()
    assert _passes(sched) == 1
    assert time.monotonic() - start < 2.5   # the 0.05 s pass, not the 3 s one


@pytest.mark.workflow
def test_the_workflow_installs_it(tmp_path):
    """Parsing the workflow (a dry run) replaces the scheduler's timer in that process."""
    work = copy_project(tmp_path / "w", TINY)
    code = ("from snakemake.cli import main\n"
            "from snakemake.scheduling.job_scheduler import JobScheduler as J\n"
            "try:\n    main(['-n', '--quiet', 'rules', '--cores', '1', '--configfile', "
            "'tiny.yaml'])\nexcept SystemExit:\n    pass\n"
            "print('one timer:', getattr(J._schedule_reevalutation, 'keeps_one_timer', False))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=work, capture_output=True, text=True,
                         timeout=300)
    assert "one timer: True" in out.stdout, out.stdout[-2000:] + out.stderr[-2000:]
