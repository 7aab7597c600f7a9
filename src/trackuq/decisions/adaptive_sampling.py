"""How many local-model realizations an inspection gets: fixed, or adaptive Monte Carlo.

Realizations of (stretch, tau) are run chunk by chunk: chunk c holds realizations
[c * chunk_size, min((c + 1) * chunk_size, n_realizations)), and realization i is seeded by
(seed, stretch, tau, i) (trackuq.track_model.local_model.sample_local,
trackuq.output_noise.model.apply_to_table), so it is bitwise the same whatever the chunking and
wherever the sampling stops.

* ``adaptive: false``: every inspection gets ``n_realizations`` (the paper's fixed 2,000).
* ``adaptive: true``: after the chunk that reaches ``min_realizations`` and after every chunk
  from then on (a *look*), the exceedance decision of every indicator and of "any" is taken
  (trackuq.decisions.exceedance.decide_sample, the same code as the evolution stage: the tail
  model where its gate accepts it, else the count; below / above / undecided at
  ``evolution.confidence``). Sampling stops at the first look where none is undecided, or at
  ``n_realizations`` (the cap). The count's interval is a confidence sequence, valid at every
  n at once, so looking after every chunk and stopping on it keeps its wrong-decision rate at
  most 1 - confidence; the tail model's rate under the looks is measured (docs/validation.md,
  section Decisions).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd

from trackuq.decisions.exceedance import decide_events, decide_sample, decisions_at_level
from trackuq.dynamics.indicators import INDICATOR_LABELS
from trackuq.errors import DataError, DataWarning
from trackuq.settings import SectionSettings

#: Why an inspection's sampling stopped (``sampling.csv`` column ``stopped_because``).
STOP_REASONS = {
    "decided": "every decision certain",
    "cap": "cap of realizations reached with a decision still undecided",
    "fixed": "fixed number of realizations",
    "screened": "decided on the fast train model within its measured margin (no train runs)",
}


@dataclass(frozen=True)
class LocalSamplingSettings(SectionSettings):
    """Config section ``local_model``: how many realizations each inspection gets."""

    SECTION: ClassVar[str] = "local_model"
    n_realizations: int
    chunk_size: int
    adaptive: bool
    min_realizations: int

    def __post_init__(self):
        if self.adaptive and self.min_realizations > self.n_realizations:
            # a small cap is a valid choice (a quick look at a line): the first look is the cap
            warnings.warn(DataWarning(
                f"config: 'local_model.min_realizations' ({self.min_realizations}) exceeds "
                f"'local_model.n_realizations' ({self.n_realizations}), the cap of the adaptive "
                f"sampling: every inspection gets {self.n_realizations} realizations"),
                stacklevel=2)
            object.__setattr__(self, "min_realizations", self.n_realizations)

    @property
    def n_chunks(self) -> int:
        """Chunks needed to reach the cap (all of them in fixed mode)."""
        return -(-self.n_realizations // self.chunk_size)

    def chunk_span(self, chunk: int) -> list[int]:
        """Realizations [start, stop) of a chunk; only the last chunk changes when the cap grows."""
        chunk = int(chunk)
        if not 0 <= chunk < self.n_chunks:
            raise DataError(f"chunk {chunk} outside 0..{self.n_chunks - 1}")
        start = chunk * self.chunk_size
        return [start, min(start + self.chunk_size, self.n_realizations)]

    @property
    def first_look(self) -> int:
        """Chunk after which the first decision is taken (the one reaching min_realizations)."""
        return max(0, -(-self.min_realizations // self.chunk_size) - 1)

    def is_last_chunk(self, chunk: int) -> bool:
        return int(chunk) == self.n_chunks - 1


def look_decision(c_mod: pd.DataFrame, thresholds: dict, settings: LocalSamplingSettings,
                  chunk: int, confidence: float, risk_level: float,
                  method: str = "one_sided", **tail) -> dict:
    """The decision after ``chunk``: a JSON-ready dict with ``stop`` (bool), ``reason``,
    ``n_realizations`` (run so far), ``n_valid`` (with indicators), ``n_more`` (further
    realizations the sample implies for the undecided, None when no finite number) and per
    label the decision, the test that decided it, its interval and tail bounds.

    ``c_mod``: one row per realization run so far (columns realization, c1..c9; rows with NaN
    are diverged runs, left out of the decisions and reported). ``tail``: the tail-model options
    (trackuq.decisions.exceedance.decision_options).
    """
    labels = [lab for lab in INDICATOR_LABELS if lab in c_mod.columns]
    values = c_mod[labels].to_numpy(float)
    ok = np.isfinite(values).all(axis=1)
    c_star = np.array([thresholds[lab] for lab in labels], dtype=float)
    n_run = int(len(c_mod))
    expected = settings.chunk_span(chunk)[1]
    if n_run != expected:
        raise DataError(f"look after chunk {chunk}: {n_run} realizations given, expected "
                        f"{expected}")
    table = decide_sample(values[ok] / c_star, labels, confidence, risk_level, method, **tail)
    undecided = table.loc[table["decision"] == "undecided", "indicator"].tolist()
    if not settings.adaptive:
        stop, reason = settings.is_last_chunk(chunk), "fixed"
    elif not undecided:
        stop, reason = True, "decided"
    elif settings.is_last_chunk(chunk):
        stop, reason = True, "cap"
    else:
        stop, reason = False, "continue"
    more = table.loc[table["decision"] == "undecided", "n_more"]
    n_more = 0 if more.empty else (None if more.isna().any() else int(more.max()))

    def number(v):
        return None if pd.isna(v) else float(v)

    return {
        "chunk": int(chunk), "stop": bool(stop), "reason": reason,
        "n_realizations": n_run, "n_valid": int(ok.sum()), "undecided": undecided,
        "n_more": n_more, "confidence": confidence, "risk_level": risk_level,
        "interval": method,
        "decisions": {r.indicator: {"decision": r.decision, "decided_by": r.decided_by,
                                    "n_exceed": int(r.n_exceed), "ci_low": float(r.ci_low),
                                    "ci_high": float(r.ci_high), "tail_p_low": number(r.tail_p_low),
                                    "tail_p_high": number(r.tail_p_high),
                                    "gof_p": number(r.gof_p), "tail_note": r.tail_note,
                                    "n_more": None if pd.isna(r.n_more) else int(r.n_more)}
                      for r in table.itertuples()},
    }


def sampling_row(tau: int, decision: dict) -> dict:
    """One row of a stretch's ``sampling.csv`` from the final look of an inspection:
    ``decided_by`` lists, per label, the test that decided it (tail_model, count, implied,
    none); ``n_more`` the further realizations the sample implies (empty: no finite number,
    or a fixed design without looks)."""
    decisions = decision.get("decisions", {})
    n_more = decision.get("n_more", None if not decisions else 0)
    return {"tau": int(tau), "n_realizations": decision["n_realizations"],
            "n_valid": decision["n_valid"], "n_chunks": decision["chunk"] + 1,
            "stopped_because": decision["reason"],
            "explanation": STOP_REASONS.get(decision["reason"], decision["reason"]),
            "undecided": "; ".join(decision["undecided"]),
            "decided_by": "; ".join(f"{lab}: {d.get('decided_by', 'count')}"
                                    for lab, d in decisions.items()),
            "n_tail_model": sum(d.get("decided_by") == "tail_model" for d in decisions.values()),
            "n_more": pd.NA if n_more is None else int(n_more)}


def fixed_decision(n_realizations: int) -> dict:
    """The record of an inspection sampled with a fixed number of realizations."""
    return {"chunk": -1, "stop": True, "reason": "fixed", "n_realizations": int(n_realizations),
            "n_valid": int(n_realizations), "undecided": []}


def simulate_stopping(p, settings: LocalSamplingSettings, confidence: float, risk_level: float,
                      rng: np.random.Generator, method: str = "one_sided"):
    """The adaptive rule on Bernoulli(p) draws for one event (no train): (decision, n used).

    Used by the calibration target and the tests; the same looks and interval as the workflow.
    """
    decision, used = simulate_stopping_many(p, settings, confidence, risk_level, rng, 1, method)
    return str(decision[0]), int(used[0])


def _looks(settings: LocalSamplingSettings) -> np.ndarray:
    return np.array([settings.chunk_span(c)[1] for c in range(settings.first_look,
                                                              settings.n_chunks)])


def _first_decided(decisions: np.ndarray, looks: np.ndarray, adaptive: bool, cap: int):
    """(decision, n used) per row of (R, n_looks) look decisions."""
    decided = decisions != "undecided"
    if not adaptive:
        return decisions[:, -1], np.full(decisions.shape[0], cap)
    first = np.where(decided.any(axis=1), decided.argmax(axis=1), decisions.shape[1] - 1)
    rows = np.arange(decisions.shape[0])
    used = np.where(decided.any(axis=1), looks[first], cap)
    return decisions[rows, first], used


def simulate_stopping_many(p, settings: LocalSamplingSettings, confidence: float,
                           risk_level: float, rng: np.random.Generator, n_rep: int,
                           method: str = "one_sided"):
    """:func:`simulate_stopping` for ``n_rep`` independent Bernoulli(p) streams, vectorised:
    (decisions, n used), two (n_rep,) arrays."""
    looks = _looks(settings)
    k = np.cumsum(rng.random((int(n_rep), settings.n_realizations)) < p, axis=1)
    decisions = decisions_at_level(k[:, looks - 1], looks[None, :], confidence, risk_level,
                                   method)
    return _first_decided(decisions, looks, settings.adaptive, settings.n_realizations)


def simulate_sampler(log_ratios, settings: LocalSamplingSettings, confidence: float,
                     risk_level: float, method: str = "one_sided", **tail):
    """The adaptive rule with the tail model on R streams of one event, ``log_ratios``
    (R, cap) of ln(C / c*) (realization i of stream r at [r, i]): the decisions of
    trackuq.decisions.exceedance.decide_events at every look, stopping at the first decided.
    Returns (decision, n used, decided_by), three (R,) arrays."""
    x = np.asarray(log_ratios, dtype=float)
    looks = _looks(settings)
    if x.shape[1] < looks[-1]:
        raise DataError(f"simulate_sampler: {x.shape[1]} realizations per stream, the cap is "
                        f"{looks[-1]}")
    dec = np.empty((x.shape[0], looks.size), dtype=object)
    by = np.empty_like(dec)
    for j, n in enumerate(looks):
        ev = decide_events(x[:, :n], confidence, risk_level, method, **tail)
        dec[:, j], by[:, j] = ev["decision"], ev["decided_by"]
    dec = dec.astype(str)
    decision, used = _first_decided(dec, looks, settings.adaptive, settings.n_realizations)
    idx = np.searchsorted(looks, used)
    idx = np.minimum(idx, looks.size - 1)
    return decision, used, by.astype(str)[np.arange(x.shape[0]), idx]


__all__ = ["LocalSamplingSettings", "look_decision", "sampling_row", "fixed_decision",
           "simulate_stopping", "simulate_stopping_many", "simulate_sampler", "STOP_REASONS"]
