"""TrainSimulator: one assembled train model, many track realizations, with step control.

The Exudyn model is built once; :meth:`TrainSimulator.run` writes a new realization into the
rail tables the compiled model points at and reruns from the same state, which gives the same
result as a fresh build. The lead-in is shared: the model runs once on perfect track until
wheelset 1 is ``LEAD_MARGIN_M`` before the irregularities' taper, and every realization starts
from that state with those records in front (measured on the default consist at 300 km/h, S0007
at tau_12 and German low- and high-interference track: c_1..c_9 within 5e-6 of a run through the
lead-in). Outputs are unfiltered SI signals at the output rate, each with the track position s of
its body (0 at the stretch start, negative in the lead-in). A run ends when every accelerometer
has ``simulation.run_out_s`` of signal past the stretch and every wheelset with recorded forces
``simulation.force_run_out_s``.

Channels are named by the caller (``channels``): ``ws{n}_Y_L``, ``ws{n}_Y_R``, ``ws{n}_Q_L``,
``ws{n}_Q_R`` for the wheel forces of wheelset n, ``{sensor}_lat_acc``, ``{sensor}_vert_acc``,
``{sensor}_long_acc`` for an accelerometer of the vehicle file. Accelerations are what a
body-fixed accelerometer at the sensor point records: the point's acceleration (Exudyn
SensorBody at a local position: a_G + w' x r + w x (w x r), the lever-arm terms of Eqs 17-18)
plus the gravity component the body's roll (pitch) puts on its lateral (longitudinal) axis,
g phi (-g theta), without the static 1 g. Force sign convention: Q = vertical wheel load (> 0 in
contact); Y = lateral force of the wheel on the rail along +y (left), so Y_R + Y_L is the
track-shift force, positive to the left.

Step control (no indicator may depend on the time step): every run is made at
``simulation.step_s`` h. A run that passes a *severe contact event* (a 2 m mean flange-side
Y/Q above ``STEP_CHECK_MAX_YQ`` on the stretch, a wheel unloaded below
``STEP_CHECK_MIN_Q_RATIO`` of its static load at any instant, or a failed solve) is refined at
h/2, h/4, ... down to ``simulation.min_step_s`` until its figures (the caller's
``figures(response)``, default :func:`force_figures`) change by less than
``simulation.step_tolerance`` between two steps; the finest run is kept. A refined run restarts
from the state the run at h stored ``REFINE_LEAD_S`` before its first contact event (flange
contact, or a wheel below ``EVENT_UNLOADED`` of its static load) and keeps the records before
it (a failed run is refined from the start); ``REFINE_TAIL_S`` after the last severe event the
run at h stands again if its state there agrees with the finer run's (``REST_MATCH_*``), else it
goes on at h from the finer run's state, unless a severe event comes in that tail or after. A
step finer than the output period is sampled at every step and anti-aliased to the output rate
(the wheel on its contact spring rings near 400 Hz; sampling it plainly made the 20 Hz-filtered
peaks scatter by 2-4 % between steps). The criterion was measured on the default consist at 300 km/h against
runs at h/4: with no severe event, c_1..c_9 and the maximum Y/Q at h stayed within 0.7 % on
German low-interference track (4 seeds), 1.2 % over an isolated 12 mm lateral defect (flange
contact of 94 kN), 0.8 % in an R = 4000 m curve; the runs past it (German high-interference
track, Y/Q up to 0.9, wheel lift: 0.1-1.5 % off at h, within 0.15 % once refined; the cone law on
rigid track over an 8 mm defect, whose flange impact lifts the wheel at fine steps: 2.3 % off
at h, 1.3 % once refined) were within the tolerance of runs at h/4. The steps tried, the
changes, the trigger, where the refinement started and whether the figures converged are
recorded in ``RawResponse.info["step_control"]``.

Safety: on the stretch, the 2 m sliding means of the flange-side Y/Q of every wheel (Nadal-type)
and of Q/Q0 (wheel lift) are compared with ``safety.max_YQ`` and ``safety.min_Q_ratio`` of the
vehicle file; a run past either gets status "safety" with the reason, its signals are kept.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from .consist import G, Vehicle, load_vehicle
from .model import TrainModel
from .track import MIN_WAVELENGTH_M, RailTable, TrackDesign

_WHEEL_CHANNEL = re.compile(r"^ws(\d+)_(Y|Q)_(L|R)$")
_ACC_CHANNEL = re.compile(r"^(\w+?)_(lat|vert|long)_acc$")
_ACC_COMPONENT = {"long": 0, "lat": 1, "vert": 2}
#: Severe contact events that make the step control repeat a run at half the step (see the
#: module docstring): 2 m mean flange-side Y/Q above, or an instantaneous wheel load (any
#: wheel, whole run) below this fraction of its static value. Measured on the default consist
#: (profiles, flexible track): runs whose lowest wheel load was 0.09-0.36 Q0 (eleven of nineteen
#: stretches of the synthetic line at tau_12, German high-interference track) changed c1..c9
#: by 0.14-0.8 % at h/2, so 0.4 Q0 repeated more than half the runs of a rough line for
#: nothing; the run that needed the finer step (cone law, rigid track, 8 mm defect: Y/Q 14 %
#: off at h) went down to 0.12 Q0 at h and lifted the wheel at h/4. 0.25 keeps twice that
#: margin and still repeats 2 of the 19 stretches.
STEP_CHECK_MAX_YQ = 0.6
STEP_CHECK_MIN_Q_RATIO = 0.25
#: A run with a severe event is refined from the state stored at least REFINE_LEAD_S before its
#: first contact event (flange contact or unloading, see EVENT_FLANGE_N): up to there the wheels
#: ran on their treads at more than half their static loads, where the step is right. Not from
#: the first severe event: with the cone law on rigid track over an 8 mm defect the run at h
#: first passed 0.25 Q0 0.8 s after a flange impact that lifts the wheel at h/4 (refined from
#: the severe event only, its figures stayed 2.3 % off those at h/4).
#: Measured on German high-interference track (default consist, 300 km/h): a restart from a
#: stored state departs from the continuous run by at most 0.7 kN in a wheel load, fading
#: below 20 N within 0.25 s (the step's own effect there is several kN per sample).
REFINE_LEAD_S = 0.1
#: ... and refined until this long after the last severe event of the run at h (its wheel's
#: response has faded, see the restart measurement), from where the run goes on at h; unless
#: the finer run has a severe event in its last REFINE_TAIL_S, or the rest at h has one.
REFINE_TAIL_S = 0.3
#: There, the run at h stands (its records are kept, no rerun) when every wheelset's lateral
#: displacement, lateral velocity and yaw in its stored state agree with the finer run's within
#: these; otherwise the run at h is repeated from the finer run's state. Measured on the default
#: consist at 300 km/h (German high-interference track, seeds 1-6; the cone law on rigid track
#: over an 8 mm defect): the two states differed by at most 0.15 mm, 4.9 mm/s and 0.08 mrad;
#: keeping the run at h changed c1..c9 and the maximum Y/Q by at most 0.07 % against the rerun
#: from the finer state, left their distance to runs at h/4 unchanged (0.12-1.73 %), and saved
#: 0.1-0.5 CPU-s of the 1.6-1.9 a run costs there. The bounds are about twice those figures.
#: Checked on cases not used to set them (seeds 7-12; the three stretches of the synthetic line
#: at tau_12 that are refined): the run at h stood in all, within 0.23 % of the rerun.
REST_MATCH_Y_M = 3e-4
REST_MATCH_VY_M_S = 0.01
REST_MATCH_YAW_RAD = 2e-4
#: A restarted run's samples are used from this long after its start to this long before its end:
#: the reach of the anti-aliasing filter of a step finer than the output period (scipy's FIR
#: decimation, 20 taps per side at any factor: 25 ms at 400 Hz).
SPLICE_EDGE_S = 0.03
#: Every run starts from the state of a shared run on perfect track when wheelset 1 is this far
#: (m) before the irregularities' taper: the band limit (6th-order Butterworth at 2 m, forward
#: and backward) and the rail splines carry a realization less than this far ahead of its taper.
LEAD_MARGIN_M = 10.0
#: A flange zone carrying more than this normal force (N) is reported as flange contact, a
#: wheel below this fraction of its static load as unloaded.
EVENT_FLANGE_N = 2000.0
EVENT_UNLOADED = 0.5
#: Floors of the relative change of the step-control figures (forces N, accelerations m/s^2).
FIGURE_FLOOR_N = 1000.0


@dataclass
class RawResponse:
    """Unfiltered response of one run. ``channels``: name -> (s_m, values), SI units."""

    status: str                      # "ok", "diverged" or "safety"
    reason: str
    fs: float
    t: np.ndarray
    channels: dict = field(default_factory=dict)
    max_YQ: float = float("nan")     # max over wheels of the 2 m mean Y/Q (flange side) on the stretch
    min_Q_ratio: float = float("nan")  # min over wheels of the 2 m mean Q / Q0 on the stretch
    info: dict = field(default_factory=dict)


def default_channels(veh: Vehicle) -> tuple[str, ...]:
    """Every wheel force of every wheelset and the lateral and vertical axis of every sensor."""
    out = [f"ws{n}_{q}_{s}" for n in range(1, veh.n_wheelsets + 1) for q in "YQ" for s in "LR"]
    out += [f"{key}_{axis}_acc" for key in veh.sensors for axis in ("lat", "vert")]
    return tuple(out)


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


class TrainSimulator:
    """Build the train model for a design geometry once; run it on many irregularity fields.

    ``channels``: the raw channels to record (names above; default :func:`default_channels`);
    ``figures(response) -> (array, floors)``: what the step control compares between two steps
    (default: :func:`force_figures` with a 1 kN floor); ``min_wavelength_m``: the band limit of
    the irregularities (:func:`trackuq.vehicle.track.band_limit`); ``track_model``: "flexible"
    or "rigid" (default: the vehicle file's)."""

    def __init__(self, vehicle: Vehicle | str, design: TrackDesign, step_m: float = 0.5,
                 speed_kmh: float | None = None, time_step_s: float | None = None,
                 initial: dict | None = None, extra_sensors: tuple = (),
                 channels: Sequence[str] | None = None,
                 figures: Callable[[RawResponse], tuple[np.ndarray, np.ndarray]] | None = None,
                 min_wavelength_m: float = MIN_WAVELENGTH_M, track_model: str | None = None,
                 record_bumpstops: bool = False):
        veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
        self.vehicle, self.design = veh, design
        sim = veh.simulation
        self.V = (veh.speed_kmh if speed_kmh is None else float(speed_kmh)) / 3.6
        self.h = float(time_step_s if time_step_s is not None else sim["step_s"])
        self.min_h = min(float(sim["min_step_s"]), self.h)
        self.step_tolerance = float(sim["step_tolerance"])
        self.fs = float(sim["output_hz"])
        self.figures = figures
        taper = float(sim["taper_m"])
        lead_t = float(sim["lead_in_s"])
        self.s_front0 = -(taper + self.V * lead_t)
        ws1 = veh.body("wheelset_1").x
        xs = np.array([b.x for b in veh.bodies])
        length = ws1 - xs.min()
        run_out = float(sim["run_out_s"])
        self.rails = RailTable(design.length_m, step_m, self.s_front0 - length - 10.0,
                               design.length_m + length + (run_out + 1.0) * self.V + 20.0,
                               taper, min_wavelength_m)
        self.model = TrainModel(veh, design, self.rails, self.V, self.h, self.s_front0,
                                initial=initial, extra_sensors=extra_sensors, track_model=track_model,
                                record_bumpstops=record_bumpstops)
        if design.starts_in_curve():
            self.model.settle_in_curve(float(sim["curve_ramp_s"]) + float(sim["curve_settle_s"]))
        self.x_shift = self.model.x_shift
        self.channels = tuple(default_channels(veh) if channels is None else channels)
        self._wheel_ch, self._acc_ch = {}, {}
        self._ws_s0 = self.x_shift + np.array([veh.body(f"wheelset_{n}").x
                                                for n in self.model.ws_numbers])
        starts, ends = [], []          # each channel's body position at t = 0, its run-out
        force_run_out = float(sim["force_run_out_s"])
        for name in self.channels:
            mw, ma = _WHEEL_CHANNEL.match(name), _ACC_CHANNEL.match(name)
            if mw:
                n = int(mw.group(1))
                if not 1 <= n <= veh.n_wheelsets:
                    raise ValueError(f"channel {name!r}: the consist has wheelsets 1..{veh.n_wheelsets}")
                self._wheel_ch[name] = (n, mw.group(2), 0 if mw.group(3) == "L" else 1)
                starts.append(self._ws_s0[n - 1])
                ends.append(force_run_out)
            elif ma and ma.group(1) in veh.sensors:
                key = ma.group(1)
                sd = veh.sensors[key]
                s0 = self.x_shift + veh.body(sd["body"]).x + sd["position"][0]
                self._acc_ch[name] = (key, _ACC_COMPONENT[ma.group(2)], s0)
                starts.append(s0)
                ends.append(run_out)
            else:
                raise ValueError(f"channel {name!r}: expected ws<n>_<Y|Q>_<L|R> or "
                                 f"<sensor>_<lat|vert|long>_acc with a sensor of {sorted(veh.sensors)}")
        if not starts:
            starts, ends = [self._ws_s0[0]], [run_out]
        # the run ends when every channel has its run-out of signal past the stretch
        t_end = max((design.length_m - s0) / self.V + r for s0, r in zip(starts, ends, strict=True))
        self.t_end = math.ceil(t_end * self.fs) / self.fs
        self._lead = self._lead_in(taper)

    def _lead_in(self, taper: float):
        """The shared lead-in: the run on perfect track until wheelset 1 is LEAD_MARGIN_M before
        the irregularities' taper (rounded down to the model's snapshot period), its records and
        its end state; None when that is under one snapshot period. Every run starts from this
        state: up to there every wheel has run on rails that no realization changes."""
        m = self.model
        t_lead = (-taper - LEAD_MARGIN_M - self.s_front0) / self.V
        t_lead = math.floor(t_lead / m.snapshot_dt + 1e-9) * m.snapshot_dt
        if t_lead < m.snapshot_dt or t_lead >= self.t_end:
            return None
        self.rails.set_irregularities(np.zeros((4, self.rails.n_points)))
        m.solve(t_lead, self.h)
        state = m.snapshots[-1]
        if abs(state[0] - t_lead) > 1e-9:
            raise RuntimeError(f"lead-in: the last stored state is at {state[0]} s, not {t_lead} s")
        resp = self._collect(0.0)
        n = int(round(t_lead * self.fs))
        channels = {k: (sv[:n], v[:n]) for k, (sv, v) in resp.channels.items()}
        info = {k: v[:n] for k, v in resp.info.items()}
        return state, RawResponse("ok", "", self.fs, resp.t[:n], channels, info=info)

    def _after_lead(self, piece: RawResponse) -> RawResponse:
        """A run started from the shared lead-in's end state with the lead-in's records before."""
        _, lead = self._lead
        channels = {k: (np.concatenate([sv, piece.channels[k][0]]),
                        np.concatenate([v, piece.channels[k][1]]))
                    for k, (sv, v) in lead.channels.items()}
        info = {k: np.concatenate([v, piece.info[k]]) for k, v in lead.info.items()}
        return RawResponse("ok", "", self.fs, np.concatenate([lead.t, piece.t]), channels, info=info)

    # ------------------------------------------------------------------
    def static_wheel_loads(self) -> np.ndarray:
        """Static vertical load of each wheel (N), index i-1 for wheelset i (both wheels equal)."""
        return self.vehicle.wheel_load.copy()

    def _figures(self, resp: RawResponse) -> tuple[np.ndarray, np.ndarray]:
        if self.figures is not None:
            try:
                return self.figures(resp)
            except Exception:          # a run too short for the caller's figures: compare none
                return np.full(1, np.nan), np.ones(1)
        f = force_figures(resp, self.design.length_m)
        return f, np.full(f.size, FIGURE_FLOOR_N)

    def _attempt(self, t_end: float, h: float, start: tuple | None = None):
        c0, w0 = time.process_time(), time.perf_counter()
        err, resp = "", None
        try:
            self.model.solve(t_end, h, start=start)
            resp = self._collect(0.0 if start is None else float(start[0]))
            bad = [k for k, (_, v) in resp.channels.items() if not np.all(np.isfinite(v))]
            if bad:
                err = f"non-finite values in {', '.join(bad[:4])}"
        except Exception as exc:          # Exudyn raises RuntimeError/ValueError on divergence
            err = f"{type(exc).__name__}: {str(exc).strip()[:200]}"
        rec = dict(h=h, cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - w0, error=err)
        if start is not None:
            rec["from_s"] = round(float(start[0]), 6)
        return resp, err, rec

    def run(self, irregularities_mm, t_end: float | None = None) -> RawResponse:
        """Simulate one realization: (4, N_s+1) mm, channels lateral, vertical, cant, gauge, with
        the step control of the module docstring."""
        self.rails.set_irregularities(irregularities_mm)
        t_end = self.t_end if t_end is None else float(t_end)
        m = self.model
        lead = self._lead if self._lead is not None and t_end > self._lead[0][0] else None
        coarse, err, rec = self._attempt(t_end, self.h, None if lead is None else lead[0])
        coarse_states = m.snapshots          # the run at h's stored states (a new list per solve)
        if lead is not None and not err:
            coarse = self._after_lead(coarse)
        tries = [rec]
        trigger, change, converged = "", float("nan"), False
        best, best_fig, best_h, start = None, None, None, None
        if err:
            trigger = "solver failed"
        else:
            best, best_h = coarse, self.h
            best_fig, floor = self._figures(coarse)
            self._safety(coarse)
            events, q_instant = self._events(coarse)
            rec.update(events=events, max_YQ=coarse.max_YQ, min_Q_ratio=coarse.min_Q_ratio)
            trigger = self._severe(coarse, q_instant)
            converged = not trigger
            if trigger and 0.5 * self.h >= self.min_h * (1.0 - 1e-9):
                t_first = self._event_times(coarse)
                t_first = t_first[0] if t_first.size else 0.0
                start = m.snapshot_before(t_first - REFINE_LEAD_S)
        h = self.h
        while not converged and 0.5 * h >= self.min_h * (1.0 - 1e-9):
            # refine the run from the state stored before its first contact event (from the
            # start if the run at h failed), see REFINE_LEAD_S
            h *= 0.5
            if start is None:
                resp, err, rec = self._attempt(t_end, h)
                tries.append(rec)
            else:
                resp, err, rec = self._refined(coarse, coarse_states, start, h, t_end, tries)
            if err:
                continue
            fig, floor = self._figures(resp)
            self._safety(resp)
            events, q_instant = self._events(resp)
            rec.update(events=events, max_YQ=resp.max_YQ, min_Q_ratio=resp.min_Q_ratio)
            if best is None:
                # the first run that succeeded, at a finer step: kept unless it has events too
                severe = self._severe(resp, q_instant)
                trigger = "; ".join(filter(None, [trigger, severe]))
                converged = not severe
            else:
                change = relative_change(best_fig, fig, floor)
                rec["change"] = change
                converged = change <= self.step_tolerance
            best, best_fig, best_h = resp, fig, h
        m.h = self.h
        runs = [r for r in tries if not r.get("part")]      # one per step tried
        control = dict(steps_s=[r["h"] for r in runs], changes=[r.get("change") for r in runs],
                       trigger=trigger, events=runs[-1].get("events", ""),
                       refined_from_s=None if start is None else round(float(start[0]), 6),
                       refined_to_s=runs[-1].get("refined_to_s"), rest=runs[-1].get("rest"),
                       verified=len(runs) > 1 and best is not None and np.isfinite(change),
                       converged=bool(converged), tolerance=self.step_tolerance)
        if best is None:
            steps = ", ".join(f"{r['h']:g}" for r in runs)
            return RawResponse("diverged", f"diverged at every step tried ({steps} s): {err}",
                               self.fs, np.zeros(0), {},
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

    def _refined(self, coarse: RawResponse, coarse_states: list, start, h: float, t_end: float,
                 tries: list):
        """The run at h from ``start`` (a state the run at self.h stored before its first
        contact event) until t2, REFINE_TAIL_S after the coarse run's last severe event; after
        t2 the coarse run itself when its stored state at t2 (``coarse_states``) agrees with the
        finer run's (REST_MATCH_*), else a run at self.h from the finer run's state there; the
        finer run goes on to the end instead when it has a severe event in its last
        REFINE_TAIL_S or the rest at self.h has one. Returns (the spliced response, error, the
        record of the finer run, whose "rest" says which of the three came after t2)."""
        m = self.model
        dt = m.snapshot_dt
        t_sev = self._event_times(coarse, severe=True)
        t2 = math.ceil((t_sev[-1] + REFINE_TAIL_S) / dt - 1e-9) * dt if t_sev.size else t_end
        t_fine = math.ceil((t2 + 2.0 * SPLICE_EDGE_S) * self.fs - 1e-6) / self.fs
        if t_fine >= t_end - REFINE_TAIL_S:           # no rest worth a restart
            piece, err, rec = self._attempt(t_end, h, start)
            tries.append(rec)
            return (None if err else self._splice(coarse, piece)), err, rec
        piece, err, rec = self._attempt(t_fine, h, start)
        tries.append(rec)
        if err:
            return None, err, rec
        resp = self._splice(coarse, piece)
        fine_state = m.snapshot_before(t2)
        rest = None
        if not np.any(self._event_times(piece, severe=True) > t2 - REFINE_TAIL_S):
            rec["refined_to_s"] = round(float(fine_state[0]), 6)
            if self._states_agree(coarse_states, fine_state):
                rec["rest"] = "run at h"      # its records after the finer run's stand
                return resp, "", rec
            rest, err_r, rec_r = self._attempt(t_end, self.h, fine_state)
            rec_r["part"] = "rest"
            tries.append(rec_r)
            if err_r or np.any(self._event_times(rest, severe=True) > t2):
                rest = None
                rec.pop("refined_to_s")
            else:
                rec["rest"] = "rerun at h"
        if rest is None:                              # the finer step to the end
            rest, err_r, rec_r = self._attempt(t_end, h, fine_state)
            rec_r["part"] = "rest"
            tries.append(rec_r)
            if err_r:
                return None, err_r, rec
            rec["rest"] = "finer step"
        return self._splice(resp, rest), "", rec

    def _states_agree(self, states: list, state: tuple) -> bool:
        """Whether the stored state of ``states`` at ``state``'s time has every wheelset's
        lateral displacement, lateral velocity and yaw within REST_MATCH_* of ``state``'s."""
        match = [s for s in states if abs(s[0] - state[0]) < 1e-6]
        if not match:
            return False
        nw = len(self.model.ws_nodes)
        iy, iyaw = self.model.ltg[1:6 * nw:6], self.model.ltg[5:6 * nw:6]
        (_, q0, v0, _), (_, q1, v1, _) = match[0], state
        q0, v0, q1, v1 = (np.asarray(a) for a in (q0, v0, q1, v1))
        return bool(np.all(np.abs(q0[iy] - q1[iy]) <= REST_MATCH_Y_M)
                    and np.all(np.abs(v0[iy] - v1[iy]) <= REST_MATCH_VY_M_S)
                    and np.all(np.abs(q0[iyaw] - q1[iyaw]) <= REST_MATCH_YAW_RAD))

    @staticmethod
    def _severe(resp: RawResponse, q_instant: float) -> str:
        """The severe contact events of a run (see the module docstring), '' if none."""
        out = []
        if resp.max_YQ > STEP_CHECK_MAX_YQ:
            out.append(f"Y/Q {resp.max_YQ:.2f} > {STEP_CHECK_MAX_YQ}")
        if q_instant < STEP_CHECK_MIN_Q_RATIO:
            out.append(f"wheel load down to {q_instant:.2f} Q0 < {STEP_CHECK_MIN_Q_RATIO} Q0")
        return "; ".join(out)

    def _event_times(self, resp: RawResponse, severe: bool = False) -> np.ndarray:
        """When the contact events of a run happen: the instants of flange contact (a flange
        zone above EVENT_FLANGE_N) or of a wheel below EVENT_UNLOADED of its static load, and
        the centres of the 2 m windows whose flange-side Y/Q is above STEP_CHECK_MAX_YQ;
        ``severe``: only the severe events (a wheel below STEP_CHECK_MIN_Q_RATIO, the Y/Q)."""
        wf, t = resp.info["_wf"], resp.t
        q0 = self.vehicle.wheel_load[np.array(self.model.ws_numbers) - 1]
        qr = (wf[:, :, :, 2] / q0[None, :, None]).min(axis=(1, 2))
        if severe:
            times = [t[qr < STEP_CHECK_MIN_Q_RATIO]]
        else:
            times = [t[(qr < EVENT_UNLOADED) | (resp.info["_flange"] > EVENT_FLANGE_N)]]
        times += [tc[yq > STEP_CHECK_MAX_YQ] for _, _, tc, yq, _ in self._flange_yq(wf, t)]
        return np.sort(np.concatenate(times))

    def _splice(self, base: RawResponse, piece: RawResponse) -> RawResponse:
        """``base`` with the samples of ``piece`` (a run restarted from a state of base's run, on
        the same output grid) where piece is valid: from SPLICE_EDGE_S after its start (the reach
        of the anti-aliasing filter) to SPLICE_EDGE_S before its end, or to base's end."""
        i0 = int(round(piece.t[0] * self.fs))
        n = min(len(piece.t), len(base.t) - i0)
        e = int(math.ceil(SPLICE_EDGE_S * self.fs))
        lo, hi = e, (n if i0 + n >= len(base.t) else n - e)
        info = {k: v.copy() for k, v in base.info.items() if k.startswith("_")}
        if hi <= lo:
            return RawResponse("ok", "", self.fs, base.t, dict(base.channels), info=info)
        sl, sp = slice(i0 + lo, i0 + hi), slice(lo, hi)
        channels = {}
        for name, (s, v) in base.channels.items():
            v = v.copy()
            v[sl] = piece.channels[name][1][sp]
            channels[name] = (s, v)
        for k in info:
            info[k][sl] = piece.info[k][sp]
        return RawResponse("ok", "", self.fs, base.t, channels, info=info)

    # ------------------------------------------------------------------
    def _events(self, resp: RawResponse) -> tuple[str, float]:
        """Contact events of a run (flange contact, strong unloading) and the lowest
        instantaneous wheel load over the run relative to its static value."""
        out = []
        fl = float(resp.info["_flange"].max()) if resp.info["_flange"].size else 0.0
        if fl > EVENT_FLANGE_N:
            out.append(f"flange contact {fl / 1e3:.1f} kN")
        wf = resp.info["_wf"]
        q0 = self.vehicle.wheel_load[np.array(self.model.ws_numbers) - 1]
        qmin = (wf[:, :, :, 2] / q0[None, :, None]).min() if wf.size else 1.0
        if qmin < EVENT_UNLOADED:
            out.append(f"wheel unloaded to {qmin:.2f} Q0")
        return "; ".join(out), float(qmin)

    def _collect(self, t0: float = 0.0) -> RawResponse:
        """The last solve's records on the output grid from t0: channels, and in ``info`` the
        wheel forces ``_wf`` (n, nW, 2, 3) and the largest flange-zone normal force ``_flange``
        (n,) for the step control."""
        m = self.model
        tw, wf = m.wheel_forces()
        first = next((k for k in m.sensors if not k.endswith("__rotation")), None)
        t_last = tw[-1] if first is None else min(tw[-1], m.sensor(first)[-1, 0])
        # uniform output grid; an adaptive step reduction can put samples off the grid, so
        # every signal is interpolated onto it when its times differ
        i0 = int(round(t0 * self.fs))
        n = int(np.floor((t_last - t0) * self.fs + 1e-6)) + 1
        t = (i0 + np.arange(n)) / self.fs
        k = m.sample_factor
        fine = t[0] + np.arange((n - 1) * k + 1) * (m.sample_dt if k > 1 else 1.0 / self.fs)

        def on_grid(times, values, decimate=True):
            if times.shape[0] >= fine.size and np.max(np.abs(times[:fine.size] - fine)) < 1e-9:
                values = values[:fine.size]
            else:
                values = np.stack([np.interp(fine, times, v)
                                   for v in values.reshape(len(times), -1).T],
                                  axis=-1).reshape((fine.size,) + values.shape[1:])
            if k == 1:
                return values
            if not decimate:               # the largest value of each output period
                return np.maximum.reduceat(values, np.arange(0, fine.size, k), axis=0)[:n]
            # a step finer than the output period resolves contact modes above the output
            # Nyquist frequency (the wheel on its contact spring, ~400 Hz): anti-alias before
            # keeping every k-th sample, as a recording system does
            return signal.decimate(values, k, ftype="fir", axis=0, zero_phase=True)[:n]

        zn = m.zone_normal_forces()
        flange = (zn[..., m.flange_zones].reshape(len(zn), -1).max(axis=1)
                  if zn.size and len(m.flange_zones) else np.zeros(len(tw)))
        flange = on_grid(tw, flange, decimate=False)
        wf = on_grid(tw, wf)
        channels = {}
        for name, (key, comp, s0) in self._acc_ch.items():
            d = m.sensor(key)
            a = on_grid(d[:, 0], d[:, 1 + comp])
            if comp != 2:
                rot = m.sensor(key + "__rotation")
                ang = on_grid(rot[:, 0], rot[:, 1 + (0 if comp == 1 else 1)])
                a = a + (G if comp == 1 else -G) * np.sin(ang)
            channels[name] = (s0 + self.V * t, a)
        for name, (num, what, side) in self._wheel_ch.items():
            s = self._ws_s0[num - 1] + self.V * t
            i = num - 1
            channels[name] = (s, -wf[:, i, side, 1] if what == "Y" else wf[:, i, side, 2].copy())
        return RawResponse("ok", "", self.fs, t, channels, info={"_wf": wf, "_flange": flange})

    def _flange_yq(self, wf: np.ndarray, t: np.ndarray):
        """For each wheel over the stretch: (wheelset index, side, times, 2 m sliding mean of the
        flange-side Y/Q (nan where Q < 0.05 Q0), 2 m sliding mean of Q/Q0)."""
        nwin = max(1, int(round(float(self.vehicle.safety["window_m"]) / (self.V / self.fs))))
        kern = np.ones(nwin) / nwin
        Q0 = self.vehicle.wheel_load
        for i in range(wf.shape[1]):
            s = self._ws_s0[i] + self.V * t
            sel = (s >= 0.0) & (s <= self.design.length_m)
            if sel.sum() < nwin:
                continue
            tc = t[sel][nwin // 2:nwin // 2 + sel.sum() - nwin + 1]
            for side, sgn, lab in ((0, 1.0, "L"), (1, -1.0, "R")):
                Y = np.convolve(-sgn * wf[sel, i, side, 1], kern, "valid")   # outward on own rail
                Q = np.convolve(wf[sel, i, side, 2], kern, "valid")
                ok = Q > 0.05 * Q0[i]
                yq = np.full(Q.shape, np.nan)
                yq[ok] = Y[ok] / Q[ok]
                yield i, lab, tc, yq, Q / Q0[i]

    def _safety(self, resp: RawResponse) -> None:
        saf = self.vehicle.safety
        max_yq, min_q, where = 0.0, np.inf, ""
        for i, lab, _, yq, qr in self._flange_yq(resp.info["_wf"], resp.t):
            min_q = min(min_q, float(qr.min()))
            if np.any(np.isfinite(yq)) and np.nanmax(yq) > max_yq:
                max_yq, where = float(np.nanmax(yq)), f"wheelset {i + 1} {lab}"
        resp.max_YQ, resp.min_Q_ratio = max_yq, float(min_q)
        resp.status, resp.reason = "ok", ""
        reasons = []
        if max_yq > float(saf["max_YQ"]):
            reasons.append(f"Y/Q {max_yq:.2f} > {float(saf['max_YQ']):.2f} ({where})")
        if min_q <= float(saf["min_Q_ratio"]):
            reasons.append(f"wheel lift: 2 m mean Q/Q0 = {min_q:.2f} <= {float(saf['min_Q_ratio']):.2f}")
        if reasons:
            resp.status, resp.reason = "safety", "; ".join(reasons)
