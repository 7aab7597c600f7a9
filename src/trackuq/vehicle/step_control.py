"""Step control of a train run: no indicator may depend on the time step.

Every run is made at the simulator's step h (``simulation.step_s``). A run that passes a
*severe contact event* (a 2 m mean flange-side Y/Q above ``STEP_CHECK_MAX_YQ`` on the stretch, a
wheel unloaded below ``STEP_CHECK_MIN_Q_RATIO`` of its static load at any instant, or a failed
solve) is refined at h/2, h/4, ... down to ``simulation.min_step_s`` until its figures (the
caller's ``figures(response)``, default :func:`force_figures`) change by less than
``simulation.step_tolerance`` between two steps; the finest run is kept. A refined run keeps
the run at h wherever that has no severe event: each cluster of severe events is refined on its
own window, from the state the run at h stored ``REFINE_LEAD_S`` before the first contact event
(flange contact, or a wheel below ``EVENT_UNLOADED`` of its static load) at most
``REFINE_LOOKBACK_S`` before the cluster's first severe event, to ``REFINE_TAIL_S`` after its
last severe event (a failed run is refined from the start). There the run at h stands again if
its state agrees with the finer run's (``REST_MATCH_*``), else it goes on at h from the finer
run's state, and its own severe events make the next windows; a finer run with a severe event
in its last tail goes on at the finer step past it. A step finer than the output period is
sampled at every step and anti-aliased to the output rate (the wheel on its contact spring
rings near 400 Hz). The steps tried, the changes, the trigger, where the refinement started,
each window (``clusters``: from, to, what came after, simulated seconds at the finer step) and
whether the figures converged are recorded in
``RawResponse.info["step_control"]``. The measurements behind the thresholds are in
docs/validation.md (Train model).
"""

from __future__ import annotations

import math
import re

import numpy as np
from scipy import signal

from .response import RawResponse

_WHEEL_CHANNEL = re.compile(r"^ws(\d+)_(Y|Q)_(L|R)$")
#: Severe contact events that make the step control repeat a run at half the step (see the
#: module docstring): 2 m mean flange-side Y/Q above, or an instantaneous wheel load (any
#: wheel, whole run) below this fraction of its static value (set from measured step
#: sensitivity: docs/validation.md, Train model).
STEP_CHECK_MAX_YQ = 0.6
STEP_CHECK_MIN_Q_RATIO = 0.25
#: A cluster of severe events is refined from the state stored at least REFINE_LEAD_S before its
#: first contact event (flange contact or unloading, see EVENT_FLANGE_N): up to there the wheels
#: ran on their treads at more than half their static loads, where the step is right; not from
#: the first severe event, which can come after a flange impact that needed the finer step.
REFINE_LEAD_S = 0.1
#: ... and refined until this long after the last severe event of its cluster in the run at h
#: (its wheel's response has faded), from where the run goes on at h; the finer run goes on
#: past a severe event of its own in its last REFINE_TAIL_S.
REFINE_TAIL_S = 0.3
#: Each cluster of severe events (successive ones more than REFINE_LEAD_S + REFINE_TAIL_S apart
#: start a new one) is refined on its own window, from REFINE_LEAD_S before the first contact
#: event (any, not only severe ones) at most this long (s) before the cluster's first severe
#: event: the flange impact that leads into it (docs/validation.md, Train model).
REFINE_LOOKBACK_S = 0.3
#: There, the run at h stands (its records are kept, no rerun) when every wheelset's lateral
#: displacement, lateral velocity and yaw in its stored state agree with the finer run's within
#: these (about twice the measured differences, docs/validation.md); otherwise the run at h is
#: repeated from the finer run's state.
REST_MATCH_Y_M = 3e-4
REST_MATCH_VY_M_S = 0.01
REST_MATCH_YAW_RAD = 2e-4
#: A restarted run's samples are used from this long after its start to this long before its end:
#: the reach of the anti-aliasing filter of a step finer than the output period (scipy's FIR
#: decimation, 20 taps per side at any factor: 25 ms at 400 Hz).
SPLICE_EDGE_S = 0.03
#: A flange zone carrying more than this normal force (N) is reported as flange contact, a
#: wheel below this fraction of its static load as unloaded.
EVENT_FLANGE_N = 2000.0
EVENT_UNLOADED = 0.5
#: Floors of the relative change of the step-control figures (forces N, accelerations m/s^2).
FIGURE_FLOOR_N = 1000.0


def force_figures(resp: RawResponse, length_m: float, cutoff_hz: float = 20.0) -> np.ndarray:
    """Figures the step control compares when the caller gives none: over the stretch, the peak
    of every recorded wheel-force channel low-passed at ``cutoff_hz`` (zero phase) and the peak of
    Y_L + Y_R of each recorded wheelset."""
    sos = signal.butter(4, cutoff_hz, fs=resp.fs, output="sos")
    out = []
    sums = {}
    for name, (s, v) in sorted(resp.channels.items()):
        m = _WHEEL_CHANNEL.match(name)
        if not m:
            continue
        x = signal.sosfiltfilt(sos, v)
        sel = (s >= 0.0) & (s <= length_m)
        out.append(np.max(np.abs(x[sel])) if sel.any() else 0.0)
        if m.group(2) == "Y":
            sums.setdefault(m.group(1), [s, 0.0])[1] = sums.get(m.group(1), [s, 0.0])[1] + x
    for _, (s, x) in sorted(sums.items()):
        sel = (s >= 0.0) & (s <= length_m)
        out.append(np.max(np.abs(x[sel])) if sel.any() else 0.0)
    return np.asarray(out, float)


def relative_change(a: np.ndarray, b: np.ndarray, floor=FIGURE_FLOOR_N) -> float:
    """max_j |a_j - b_j| / max(|b_j|, floor_j): the step-control measure of agreement."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return float("inf")
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), floor))) if a.size else 0.0



class StepControl:
    """The step control of one :class:`trackuq.vehicle.runner.TrainSimulator` (``sim``): runs
    its model at its step h and finer steps through the simulator's single runs, and splices
    them."""

    def __init__(self, sim):
        self.sim = sim

    def run(self, t_end: float, use_lead_in: bool = True) -> RawResponse:
        """The realization now in the simulator's rail tables until t_end, with the step control
        of the module docstring; ``use_lead_in``: start from the shared lead-in's end state."""
        m = self.sim.model
        lead = self.sim.lead_in if use_lead_in else None
        if lead is not None and t_end <= lead[0][0]:
            lead = None
        coarse, err, rec = self.sim._attempt(t_end, self.sim.h, None if lead is None else lead[0])
        coarse_states = m.snapshots          # the run at h's stored states (a new list per solve)
        if lead is not None and not err:
            coarse = self.sim._after_lead(coarse)
        tries = [rec]
        trigger, change, converged = "", float("nan"), False
        best, best_fig, best_h, start = None, None, None, None
        if err:
            trigger = "solver failed"
        else:
            best, best_h = coarse, self.sim.h
            best_fig, floor = self.sim.step_figures(coarse)
            self.sim.assess_safety(coarse)
            events, q_instant = self.sim._events(coarse)
            rec.update(events=events, max_YQ=coarse.max_YQ, min_Q_ratio=coarse.min_Q_ratio)
            trigger = self.severe(coarse, q_instant)
            converged = not trigger
            if trigger and 0.5 * self.sim.h >= self.sim.min_h * (1.0 - 1e-9):
                # the first cluster's window: where the refinement starts (module docstring)
                start = self._state_before(coarse_states, self._window(coarse, -math.inf)[0])
        h = self.sim.h
        while not converged and 0.5 * h >= self.sim.min_h * (1.0 - 1e-9):
            # refine each cluster of severe events from a state stored before its contact
            # events (the whole run from the start if the run at h failed), see REFINE_LEAD_S
            h *= 0.5
            if start is None:
                resp, err, rec = self.sim._attempt(t_end, h)
                tries.append(rec)
            else:
                resp, err, rec = self._refined(coarse, coarse_states, h, t_end, tries)
            if err:
                continue
            fig, floor = self.sim.step_figures(resp)
            self.sim.assess_safety(resp)
            events, q_instant = self.sim._events(resp)
            rec.update(events=events, max_YQ=resp.max_YQ, min_Q_ratio=resp.min_Q_ratio)
            if best is None:
                # the first run that succeeded, at a finer step: kept unless it has events too
                severe = self.severe(resp, q_instant)
                trigger = "; ".join(filter(None, [trigger, severe]))
                converged = not severe
            else:
                change = relative_change(best_fig, fig, floor)
                rec["change"] = change
                converged = change <= self.sim.step_tolerance
            best, best_fig, best_h = resp, fig, h
        m.h = self.sim.h
        runs = [r for r in tries if not r.get("part")]      # one per step tried
        control = dict(steps_s=[r["h"] for r in runs], changes=[r.get("change") for r in runs],
                       trigger=trigger, events=runs[-1].get("events", ""),
                       refined_from_s=None if start is None else round(float(start[0]), 6),
                       refined_to_s=runs[-1].get("refined_to_s"), rest=runs[-1].get("rest"),
                       clusters=runs[-1].get("clusters", []),
                       fine_s=round(sum(c["fine_s"] for c in runs[-1].get("clusters", [])), 6),
                       verified=len(runs) > 1 and best is not None and np.isfinite(change),
                       converged=bool(converged), tolerance=self.sim.step_tolerance)
        if best is None:
            steps = ", ".join(f"{r['h']:g}" for r in runs)
            return RawResponse("diverged", f"diverged at every step tried ({steps} s): {err}",
                               self.sim.fs, np.zeros(0), {},
                               info=dict(tries=tries, t_end=t_end, step_control=control))
        for k in [k for k in best.info if k.startswith("_")]:
            best.info.pop(k)
        best.info = dict(tries=tries, t_end=t_end, time_step_s=best_h, retried=len(tries) > 1,
                         step_control=control)
        if not converged:
            note = (f"step control: figures still changed by {change:.1%} at h = {best_h:g} s"
                    if np.isfinite(change) else "step control: no finer run succeeded")
            best.reason = "; ".join(filter(None, [best.reason, note]))
        return best

    def _window(self, resp: RawResponse, after: float) -> tuple[float, float]:
        """The first refinement window after ``after`` of a run (the spliced run so far): the
        severe events after ``after`` grouped in clusters (successive events more than
        REFINE_LEAD_S + REFINE_TAIL_S apart start a new one); a cluster's window runs from
        REFINE_LEAD_S before its first contact event at most REFINE_LOOKBACK_S before its first
        severe event (not before ``after``) to REFINE_TAIL_S after its last severe event,
        rounded up to a stored state;
        windows that would overlap (a finer run's end, with its splice edges, past the next
        window's start) are one. (t_from, t2); (t_from, inf) without severe events (refine to
        the end)."""
        dt = self.sim.model.snapshot_dt
        sev = self.event_times(resp, severe=True)
        sev = sev[sev > after]
        ev = self.event_times(resp)
        ev = ev[ev > after]
        if not sev.size:
            return (float(ev[0]) - REFINE_LEAD_S if ev.size else after), math.inf
        cuts = np.flatnonzero(np.diff(sev) > REFINE_LEAD_S + REFINE_TAIL_S)
        firsts, lasts = sev[np.r_[0, cuts + 1]], sev[np.r_[cuts, sev.size - 1]]
        window = None
        for t_a, t_b in zip(firsts, lasts, strict=True):
            prior = ev[(ev < t_a) & (ev >= t_a - REFINE_LOOKBACK_S)]
            t_from = max(float(prior[0] if prior.size else t_a) - REFINE_LEAD_S, after)
            t2 = math.ceil((t_b + REFINE_TAIL_S) / dt - 1e-9) * dt
            if window is None:
                window = [t_from, t2]
            elif t_from < self._rejoin(window[1]):
                window[1] = t2                        # too close: one window
            else:
                break
        return window[0], window[1]

    def _refined(self, coarse: RawResponse, coarse_states: list, h: float, t_end: float,
                 tries: list):
        """The run at step h in each refinement window (:meth:`_window`) of the run at the
        simulator's step, spliced in, one window after the other: a window's finer run starts
        from the state the run standing there stored at or before the window's start and ends at
        its t2, where the run at the simulator's step stands again when its stored state agrees
        with the finer run's (REST_MATCH_*), else a run at the simulator's step goes on from the
        finer run's state (whose own severe events make the next windows); a finer run with a
        severe event in its last REFINE_TAIL_S goes on at h to REFINE_TAIL_S after it, and a
        window that ends less than REFINE_TAIL_S before t_end runs to the end. Returns (the
        spliced response, error, the record of the first finer run, whose "clusters" lists
        each window: from_s, to_s, rest (which of the three came after t2), fine_s (simulated
        seconds at h), and "rest", "refined_to_s" say the last window's)."""
        m = self.sim.model
        resp, states, after, fine_state = coarse, coarse_states, -math.inf, None
        clusters, first = [], None

        def fine(t_stop, state, part="cluster"):
            # a finer run from state to t_stop, spliced in; its simulated seconds are counted
            nonlocal resp, first
            piece, err, rec = self.sim._attempt(t_stop, h, state)
            if first is None:
                first = rec
            else:
                rec["part"] = part
            tries.append(rec)
            clusters[-1]["fine_s"] = round(clusters[-1]["fine_s"] + t_stop - state[0], 6)
            if not err:
                resp = self.splice(resp, piece)
            return piece, err

        while True:
            t_from, t2 = self._window(resp, after)
            if not math.isfinite(t2) and after > -math.inf:
                break                                 # no severe event after the last window
            if fine_state is not None and t_from <= fine_state[0] + 1e-9:
                state = fine_state                    # the window starts where the last ended
            else:
                state = self._state_before(states, t_from)
            clusters.append(dict(from_s=round(float(state[0]), 6), to_s=None, rest="finer step",
                                 fine_s=0.0))
            while True:
                # the finer run over the window; on to REFINE_TAIL_S after a severe event of its
                # own in its last REFINE_TAIL_S, and through the next window when that starts
                # before the run at h could stand again (to the end when that is near)
                t_fine = self._fine_end(t2, t_end)
                piece, err = fine(t_fine, state)
                if err:
                    return None, err, first
                t2_on = None if t_fine >= t_end else self._goes_on(resp, piece, t2)
                if t2_on is None:
                    break
                state, t2 = m.snapshot_before(t2), t2_on
            if t_fine >= t_end:
                break
            fine_state = m.snapshot_before(t2)
            after = float(fine_state[0])
            clusters[-1]["to_s"] = round(after, 6)
            if self._states_agree(states, fine_state):
                clusters[-1]["rest"] = "run at h"     # its records after the finer run's stand
                continue
            rest, err, rec = self.sim._attempt(t_end, self.sim.h, fine_state)
            rec["part"] = "rest"
            tries.append(rec)
            if err:                                   # the finer step to the end
                clusters[-1]["to_s"] = None
                _, err = fine(t_end, fine_state, "rest")
                if err:
                    return None, err, first
                break
            clusters[-1]["rest"] = "rerun at h"
            states = m.snapshots
            resp = self.splice(resp, rest)
        last = clusters[-1]
        first.update(clusters=clusters, rest=last["rest"])
        if last["to_s"] is not None:
            first["refined_to_s"] = last["to_s"]
        return resp, "", first

    def _goes_on(self, resp: RawResponse, piece: RawResponse, t2: float) -> float | None:
        """Where a finer run (``piece``, spliced into ``resp``) that ends its window at t2 must
        go on to instead, None if it may stop there: REFINE_TAIL_S past its own last severe
        event when that lies in its last REFINE_TAIL_S, and to the end of the next window when
        that starts before the run at h could stand again (:meth:`_rejoin`)."""
        dt = self.sim.model.snapshot_dt
        late = self.event_times(piece, severe=True)
        late = late[late > t2 - REFINE_TAIL_S]
        t_on = math.ceil((late[-1] + REFINE_TAIL_S) / dt - 1e-9) * dt if late.size else t2
        t_next, t2_next = self._window(resp, t2)
        merge = math.isfinite(t2_next) and t_next < self._rejoin(t_on)
        if not (late.size or merge):
            return None
        return max(t_on, t2_next if merge else t_on, t2 + dt)

    def _rejoin(self, t2: float) -> float:
        """The earliest start of a next window after a finer run that ends its window at t2:
        past its splice edges and one stored state, else the two windows are one."""
        return t2 + 2.0 * SPLICE_EDGE_S + self.sim.model.snapshot_dt

    def _fine_end(self, t2: float, t_end: float) -> float:
        """Where a finer run ending its window at t2 stops: past t2 by its two splice edges, on
        the output grid; t_end when that leaves less than REFINE_TAIL_S (no rest worth a
        restart)."""
        fs = self.sim.fs
        t_fine = math.ceil((t2 + 2.0 * SPLICE_EDGE_S) * fs - 1e-6) / fs
        return t_end if t_fine >= t_end - REFINE_TAIL_S else t_fine

    @staticmethod
    def _state_before(states: list, t: float) -> tuple:
        """The last of ``states`` (stored states of one solve) at or before t, else the first."""
        times = [s[0] for s in states]
        j = int(np.searchsorted(times, t + 1e-9, side="right")) - 1
        return states[max(j, 0)]

    def _states_agree(self, states: list, state: tuple) -> bool:
        """Whether the stored state of ``states`` at ``state``'s time has every wheelset's
        lateral displacement, lateral velocity and yaw within REST_MATCH_* of ``state``'s."""
        match = [s for s in states if abs(s[0] - state[0]) < 1e-6]
        if not match:
            return False
        nw = len(self.sim.model.ws_nodes)
        iy, iyaw = self.sim.model.ltg[1:6 * nw:6], self.sim.model.ltg[5:6 * nw:6]
        (_, q0, v0, _), (_, q1, v1, _) = match[0], state
        q0, v0, q1, v1 = (np.asarray(a) for a in (q0, v0, q1, v1))
        return bool(np.all(np.abs(q0[iy] - q1[iy]) <= REST_MATCH_Y_M)
                    and np.all(np.abs(v0[iy] - v1[iy]) <= REST_MATCH_VY_M_S)
                    and np.all(np.abs(q0[iyaw] - q1[iyaw]) <= REST_MATCH_YAW_RAD))

    @staticmethod
    def severe(resp: RawResponse, q_instant: float) -> str:
        """The severe contact events of a run (see the module docstring), '' if none."""
        out = []
        if resp.max_YQ > STEP_CHECK_MAX_YQ:
            out.append(f"Y/Q {resp.max_YQ:.2f} > {STEP_CHECK_MAX_YQ}")
        if q_instant < STEP_CHECK_MIN_Q_RATIO:
            out.append(f"wheel load down to {q_instant:.2f} Q0 < {STEP_CHECK_MIN_Q_RATIO} Q0")
        return "; ".join(out)

    def event_times(self, resp: RawResponse, severe: bool = False) -> np.ndarray:
        """When the contact events of a run happen: the instants of flange contact (a flange
        zone above EVENT_FLANGE_N) or of a wheel below EVENT_UNLOADED of its static load, and
        the centres of the 2 m windows whose flange-side Y/Q is above STEP_CHECK_MAX_YQ;
        ``severe``: only the severe events (a wheel below STEP_CHECK_MIN_Q_RATIO, the Y/Q)."""
        wf, t = resp.info["_wf"], resp.t
        q0 = self.sim.vehicle.wheel_load[np.array(self.sim.model.ws_numbers) - 1]
        qr = (wf[:, :, :, 2] / q0[None, :, None]).min(axis=(1, 2))
        if severe:
            times = [t[qr < STEP_CHECK_MIN_Q_RATIO]]
        else:
            times = [t[(qr < EVENT_UNLOADED) | (resp.info["_flange"] > EVENT_FLANGE_N)]]
        times += [tc[yq > STEP_CHECK_MAX_YQ] for _, _, tc, yq, _ in self.sim._flange_yq(wf, t)]
        return np.sort(np.concatenate(times))

    def splice(self, base: RawResponse, piece: RawResponse) -> RawResponse:
        """``base`` with the samples of ``piece`` (a run restarted from a state of base's run, on
        the same output grid) where piece is valid: from SPLICE_EDGE_S after its start (the reach
        of the anti-aliasing filter) to SPLICE_EDGE_S before its end, or to base's end."""
        i0 = int(round(piece.t[0] * self.sim.fs))
        n = min(len(piece.t), len(base.t) - i0)
        e = int(math.ceil(SPLICE_EDGE_S * self.sim.fs))
        lo, hi = e, (n if i0 + n >= len(base.t) else n - e)
        info = {k: v.copy() for k, v in base.info.items() if k.startswith("_")}
        if hi <= lo:
            return RawResponse("ok", "", self.sim.fs, base.t, dict(base.channels), info=info)
        sl, sp = slice(i0 + lo, i0 + hi), slice(lo, hi)
        channels = {}
        for name, (s, v) in base.channels.items():
            v = v.copy()
            v[sl] = piece.channels[name][1][sp]
            channels[name] = (s, v)
        for k in info:
            info[k][sl] = piece.info[k][sp]
        return RawResponse("ok", "", self.sim.fs, base.t, channels, info=info)
