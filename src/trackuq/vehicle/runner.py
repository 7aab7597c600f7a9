"""TrainSimulator: one assembled train model, many track realizations, with step control.

The Exudyn model is built once; :meth:`TrainSimulator.run` writes a new realization into the
rail tables the compiled model points at and reruns from the same state, which gives the same
result as a fresh build. The lead-in is shared: the model runs once on perfect track until
wheelset 1 is ``LEAD_MARGIN_M`` before the irregularities' taper, and every realization starts
from that state with those records in front (its agreement with a run through the lead-in:
docs/validation.md, Train model). Outputs are unfiltered SI signals at the output rate, each with
the track position s of its body (0 at the stretch start, negative in the lead-in). A run ends when
every accelerometer has ``simulation.run_out_s`` of signal past the stretch and every wheelset with
recorded forces ``simulation.force_run_out_s``.

Channels are named by the caller (``channels``): ``ws{n}_Y_L``, ``ws{n}_Y_R``, ``ws{n}_Q_L``,
``ws{n}_Q_R`` for the wheel forces of wheelset n, ``{sensor}_lat_acc``, ``{sensor}_vert_acc``,
``{sensor}_long_acc`` for an accelerometer of the vehicle file. Accelerations are what a
body-fixed accelerometer at the sensor point records: the point's acceleration (Exudyn
SensorBody at a local position: a_G + w' x r + w x (w x r), the lever-arm terms of Eqs 17-18)
plus the gravity component the body's roll (pitch) puts on its lateral (longitudinal) axis,
g phi (-g theta), without the static 1 g; in curves also the quasi-static specific force of the
curve in the track plane (the centripetal acceleration less the cant's share of gravity:
minus the a_y, a_z of :meth:`TrackDesign.curve_accelerations`), which the unrolled frame
applies as curve loads and a body-fixed sensor therefore reads. Force sign convention: Q = vertical
wheel load (> 0 in contact); Y = lateral force of the wheel on the rail along +y (left), so Y_R +
Y_L is the track-shift force, positive to the left.

Step control (no indicator may depend on the time step): :mod:`trackuq.vehicle.step_control`;
its record is in ``RawResponse.info["step_control"]``.

Safety: on the stretch, the 2 m sliding means of the flange-side Y/Q of every wheel (Nadal-type)
and of Q/Q0 (wheel lift) are compared with ``safety.max_YQ`` and ``safety.min_Q_ratio`` of the
vehicle file; a run past either gets status "safety" with the reason, its signals are kept.
"""

from __future__ import annotations

import math
import re
import time
from collections.abc import Callable, Sequence

import numpy as np
from scipy import signal

from .consist import G, Vehicle, load_vehicle
from .model import TrainModel
from .response import RawResponse
from .step_control import (  # noqa: F401  (re-exported: the runner's public names)
    EVENT_FLANGE_N,
    EVENT_UNLOADED,
    FIGURE_FLOOR_N,
    REFINE_LEAD_S,
    REFINE_TAIL_S,
    REST_MATCH_VY_M_S,
    REST_MATCH_Y_M,
    REST_MATCH_YAW_RAD,
    SPLICE_EDGE_S,
    STEP_CHECK_MAX_YQ,
    STEP_CHECK_MIN_Q_RATIO,
    StepControl,
    force_figures,
    relative_change,
)
from .track import MIN_WAVELENGTH_M, RailTable, TrackDesign

_WHEEL_CHANNEL = re.compile(r"^ws(\d+)_(Y|Q)_(L|R)$")
_ACC_CHANNEL = re.compile(r"^(\w+?)_(lat|vert|long)_acc$")
_ACC_COMPONENT = {"long": 0, "lat": 1, "vert": 2}
#: Every run starts from the state of a shared run on perfect track when wheelset 1 is this far
#: (m) before the irregularities' taper: the band limit (6th-order Butterworth at 2 m, forward
#: and backward) and the rail splines carry a realization less than this far ahead of its taper.
LEAD_MARGIN_M = 10.0


def default_channels(veh: Vehicle) -> tuple[str, ...]:
    """Every wheel force of every wheelset and the lateral and vertical axis of every sensor."""
    out = [f"ws{n}_{q}_{s}" for n in range(1, veh.n_wheelsets + 1) for q in "YQ" for s in "LR"]
    out += [f"{key}_{axis}_acc" for key in veh.sensors for axis in ("lat", "vert")]
    return tuple(out)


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
                                initial=initial, extra_sensors=extra_sensors,
                                track_model=track_model,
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
                    raise ValueError(f"channel {name!r}: the consist has wheelsets "
                                     f"1..{veh.n_wheelsets}")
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
                                 "<sensor>_<lat|vert|long>_acc with a sensor of "
                                 f"{sorted(veh.sensors)}")
        if not starts:
            starts, ends = [self._ws_s0[0]], [run_out]
        # the run ends when every channel has its run-out of signal past the stretch
        t_end = max((design.length_m - s0) / self.V + r for s0, r in zip(starts, ends, strict=True))
        self.t_end = math.ceil(t_end * self.fs) / self.fs
        self.step_control = StepControl(self)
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
        return RawResponse("ok", "", self.fs, np.concatenate([lead.t, piece.t]), channels,
                           info=info)

    # ------------------------------------------------------------------
    def static_wheel_loads(self) -> np.ndarray:
        """Static vertical load of each wheel (N), index i-1 for wheelset i (both wheels equal)."""
        return self.vehicle.wheel_load.copy()

    def step_figures(self, resp: RawResponse) -> tuple[np.ndarray, np.ndarray]:
        """(figures, floors) the step control compares between two steps for a response."""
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
        rec = dict(h=h, cpu_s=time.process_time() - c0, wall_s=time.perf_counter() - w0, error=err,
                   to_s=round(float(t_end), 6))
        if start is not None:
            rec["from_s"] = round(float(start[0]), 6)
        return resp, err, rec

    def run(self, irregularities_mm, t_end: float | None = None,
            use_lead_in: bool = True) -> RawResponse:
        """Simulate one realization: (4, N_s+1) mm, channels lateral, vertical, cant, gauge, with
        the step control (:mod:`trackuq.vehicle.step_control`). ``use_lead_in`` False: run
        through the lead-in from t = 0 instead of from the shared lead-in's end state."""
        self.rails.set_irregularities(irregularities_mm)
        t_end = self.t_end if t_end is None else float(t_end)
        return self.step_control.run(t_end, use_lead_in)

    def run_at_step(self, irregularities_mm, h: float | None = None) -> RawResponse:
        """One run of a realization at step h (default the simulator's) from the shared lead-in,
        without step control, its safety figures set; ``info`` keeps the records the step
        control reads ("_wf" wheel forces (n, nW, 2, 3), "_flange" the largest flange-zone
        normal force (n,))."""
        self.rails.set_irregularities(irregularities_mm)
        lead = self.lead_in
        resp, err, _ = self._attempt(self.t_end, self.h if h is None else float(h),
                                     None if lead is None else lead[0])
        self.model.h = self.h
        if err:
            return RawResponse("diverged", err, self.fs, np.zeros(0), {})
        if lead is not None:
            resp = self._after_lead(resp)
        self.assess_safety(resp)
        return resp

    def channel_s0(self, name: str) -> float:
        """Track position (m) of a recorded channel's wheelset or sensor at t = 0."""
        if name in self._wheel_ch:
            return float(self._ws_s0[self._wheel_ch[name][0] - 1])
        if name in self._acc_ch:
            return float(self._acc_ch[name][2])
        raise KeyError(f"channel {name!r} is not recorded (channels: {self.channels})")

    @property
    def lead_in(self):
        """The shared lead-in: (its end state (t, q, v, a), its records as a RawResponse), or
        None when the runs start at t = 0."""
        return self._lead

    def compute_lead_in(self) -> None:
        """(Re)compute the shared lead-in on perfect track (done once at construction)."""
        self._lead = self._lead_in(self.rails.taper)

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
        nW = len(m.ws_numbers)
        flange_ws = (zn[..., m.flange_zones].reshape(len(zn), nW, -1).max(axis=2)
                     if zn.size and len(m.flange_zones) else np.zeros((len(tw), nW)))
        flange_ws = on_grid(tw, flange_ws, decimate=False)
        flange = flange_ws.max(axis=1) if nW else np.zeros(len(flange_ws))
        wf = on_grid(tw, wf)
        channels = {}
        for name, (key, comp, s0) in self._acc_ch.items():
            d = m.sensor(key)
            a = on_grid(d[:, 0], d[:, 1 + comp])
            if comp != 2:
                rot = m.sensor(key + "__rotation")
                ang = on_grid(rot[:, 0], rot[:, 1 + (0 if comp == 1 else 1)])
                a = a + (G if comp == 1 else -G) * np.sin(ang)
            if self.design.curvature_class != "tangent" and comp != 0:
                # the body-fixed sensor feels the curve's quasi-static specific force: in the
                # track plane, minus the gravity and centrifugal share the model applies as
                # curve loads (TrackDesign.curve_accelerations), faded in as the model does
                _, ay, az = self.design.curve_accelerations(s0 + self.V * t, self.V)
                a = a - m.curve_ramp(t) * (ay if comp == 1 else az)
            channels[name] = (s0 + self.V * t, a)
        for name, (num, what, side) in self._wheel_ch.items():
            s = self._ws_s0[num - 1] + self.V * t
            i = num - 1
            channels[name] = (s, -wf[:, i, side, 1] if what == "Y" else wf[:, i, side, 2].copy())
        return RawResponse("ok", "", self.fs, t, channels,
                           info={"_wf": wf, "_flange": flange, "_flange_ws": flange_ws})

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

    def flange_contact(self, resp: RawResponse) -> tuple[float, float]:
        """(share of the stretch's length over which some wheel ran in flange contact, the
        largest flange-zone normal force on the stretch in N): flange contact is a flange zone
        carrying more than EVENT_FLANGE_N; the stretch is cut into the rail tables' steps, a
        step counts when any wheelset passed it in flange contact."""
        fl = resp.info.get("_flange_ws")
        if fl is None or not fl.size:
            return float("nan"), float("nan")
        L, step = self.design.length_m, self.rails.step
        n_cells = max(1, int(round(L / step)))
        hit = np.zeros(n_cells, bool)
        peak = 0.0
        for i in range(fl.shape[1]):
            s = self._ws_s0[i] + self.V * resp.t
            on = (s >= 0.0) & (s < L)
            if not on.any():
                continue
            peak = max(peak, float(fl[on, i].max()))
            cells = np.floor(s[on & (fl[:, i] > EVENT_FLANGE_N)] / step).astype(int)
            hit[np.clip(cells, 0, n_cells - 1)] = True
        return float(hit.mean()), peak

    def assess_safety(self, resp: RawResponse) -> None:
        """Set a run's safety figures and status (module docstring): the largest 2 m mean
        flange-side Y/Q and smallest 2 m mean Q/Q0 on the stretch against the vehicle file's
        limits, and its flange-contact share and peak (:meth:`flange_contact`)."""
        resp.flange_contact_share, resp.flange_contact_max_n = self.flange_contact(resp)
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
            reasons.append(f"wheel lift: 2 m mean Q/Q0 = {min_q:.2f} <= "
                           f"{float(saf['min_Q_ratio']):.2f}")
        if reasons:
            resp.status, resp.reason = "safety", "; ".join(reasons)
