"""Atomic output: a write that fails, or a job stopped with SIGTERM mid-write, leaves neither a
half-written file nor its temporary file behind."""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest

from trackuq.io import atomic_path, write_text


def test_a_failed_write_leaves_nothing(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("the job fails")
    assert list(tmp_path.iterdir()) == []
    write_text(target, "whole\n")
    assert [p.name for p in tmp_path.iterdir()] == ["out.csv"]


def test_sigterm_mid_write_removes_the_temporary_file(tmp_path):
    """The job is stopped (SIGTERM, as Snakemake stops its jobs) while it writes."""
    code = (
        "import os, signal, sys\n"
        "from trackuq.io import atomic_path\n"
        f"with atomic_path({str(tmp_path / 'figure.png')!r}) as tmp:\n"
        "    tmp.write_text('half')\n"
        "    os.kill(os.getpid(), signal.SIGTERM)\n"
        "    signal.pause()\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM
    assert list(tmp_path.iterdir()) == []


def test_the_sigterm_handler_is_restored(tmp_path):
    before = signal.getsignal(signal.SIGTERM)
    with atomic_path(tmp_path / "a.txt") as tmp:
        tmp.write_text("x")
    assert signal.getsignal(signal.SIGTERM) is before
