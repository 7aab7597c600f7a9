"""A fast linear model of the train for screening: frequency-response functions (FRFs) from each
irregularity channel to each raw channel the indicators read, identified from the nonlinear
train (:class:`trackuq.vehicle.TrainSimulator`, used as a black box) at the run speed.

Model. For a raw channel k recorded at its body's track position s (a wheelset, or an
accelerometer), and the four irregularity channels x_c (lateral, vertical, cant, gauge, as the
train sees them: band-limited and tapered by :class:`trackuq.vehicle.track.RailTable`),

    y_k(s) = y0_k(s) + sum_c (h_kc * x_c)(s),

with y0_k the nonlinear train's response on the perfect track of the stretch's design (so curving
and cant deficiency are exact for a perfect track) and h_kc the impulse response in s about the
body's own position (non-causal: the wheelsets ahead feel the track first). Its transfer function
H_kc(f), f = V kappa in Hz at the run speed V, is identified by the H1 estimator
(``scipy.signal.csd`` / ``scipy.signal.welch``) from one nonlinear run per input channel on a long
tangent (or circular-curve) track carrying a small Gaussian irregularity with the German
low-interference spectrum's shape in that channel only (the others zero), minus the perfect-track
run. A realization is evaluated by FFT (``scipy.fft``), the result is a :class:`LinearResponse`
with the simulator's channels and positions, and c_1..c_9 come from
:func:`trackuq.dynamics.indicators.compute_indicators`, the same filters as for the full model.

What it leaves out: the contact's nonlinearity (conicity changing with the lateral
displacement, flange contact, wheel unloading) and the time variation of a transition's
equilibrium. See the documentation (validation, whole line and screening) for how close it
comes per indicator and where it is not good enough.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.fft
from scipy import signal

from trackuq import CHANNELS
from trackuq.dynamics.indicators import REQUIRED_CHANNELS, compute_indicators
from trackuq.dynamics.monte_carlo import make_simulator
from trackuq.errors import DataError
from trackuq.io import atomic_path
from trackuq.seeds import rng
from trackuq.vehicle import TrackDesign
from trackuq.vehicle.track import MIN_WAVELENGTH_M, RailTable

#: Identification defaults: track length (m), Welch segment (s), rms of the excited channel
#: (mm; an estimate: about two thirds of the rms of German low-interference alignment, 2.2 mm in
#: the 3-150 m band: the best linear fit at the amplitudes screening meets), band (m).
IDENT_LENGTH_M = 2000.0
IDENT_SEGMENT_S = 10.24
IDENT_RMS_MM = 1.5
IDENT_BAND_M = (2.5, 400.0)


@dataclass
class LinearResponse:
    """A raw response in the form :func:`compute_indicators` reads (``RawResponse``-like)."""

    fs: float
    t: np.ndarray
    channels: dict
    status: str = "ok"
    reason: str = "linear model"
    info: dict = field(default_factory=dict)


def _track_table(length_m: float, step_m: float, s_min: float, s_max: float, taper_m: float,
                 min_wavelength_m: float) -> RailTable:
    return RailTable(length_m, step_m, s_min, s_max, taper_m, min_wavelength_m)


def seen_channels(table: RailTable, irregularities_mm, s: np.ndarray) -> np.ndarray:
    """The four channels (mm) the train sees at positions s: the rails of ``table`` after its
    taper and band limit, mapped back to lateral, vertical, cant, gauge (``irregularities_mm``
    None: the ones last set)."""
    if irregularities_mm is not None:
        table.set_irregularities(irregularities_mm)
    z_l, z_r, y_l, y_r = table.evaluate(s) * 1e3
    return np.array([0.5 * (y_l + y_r), 0.5 * (z_l + z_r), z_l - z_r, y_l - y_r])


@dataclass
class FrequencyResponse:
    """Identified FRFs H[k, c](f): raw channel k (``outputs``) per unit (mm) of channel c."""

    f_hz: np.ndarray  # (n_f,)
    H: np.ndarray  # (n_out, 4, n_f) complex, SI units per mm
    outputs: tuple[str, ...]
    speed_kmh: float
    design: dict  # the identification track's design
    settings: dict  # length, segment, scale, band, seed
    coherence: np.ndarray  # (n_out, 4, n_f) of the identification runs
    cpu_s: float = float("nan")

    def at(self, f_hz: np.ndarray) -> np.ndarray:
        """H on the frequencies f (Hz): linear interpolation of real and imaginary parts, the
        first bin's value below it, zero above the last."""
        f_hz = np.abs(np.asarray(f_hz, float))
        out = np.empty(self.H.shape[:2] + f_hz.shape, complex)
        for k in range(self.H.shape[0]):
            for c in range(4):
                h = self.H[k, c]
                out[k, c] = (np.interp(f_hz, self.f_hz, h.real, right=0.0)
                             + 1j * np.interp(f_hz, self.f_hz, h.imag, right=0.0))
        return out

    def save(self, path) -> None:
        with atomic_path(path) as tmp, open(tmp, "wb") as fh:
            np.savez(fh, f_hz=self.f_hz, H=self.H, coherence=self.coherence,
                     outputs=np.array(self.outputs), speed_kmh=self.speed_kmh,
                     design=np.array(json.dumps(self.design)),
                     settings=np.array(json.dumps(self.settings)),
                     cpu_s=self.cpu_s)

    @classmethod
    def load(cls, path) -> FrequencyResponse:
        try:
            with np.load(path) as f:
                return cls(f["f_hz"], f["H"], tuple(str(o) for o in f["outputs"]),
                           float(f["speed_kmh"]), json.loads(str(f["design"])),
                           json.loads(str(f["settings"])), f["coherence"],
                           float(f["cpu_s"]))
        except (OSError, KeyError, ValueError) as err:
            raise DataError(f"{path}: not a frequency-response file ({err})") from err


def identification_design(design: TrackDesign, length_m: float = IDENT_LENGTH_M) -> TrackDesign:
    """The track the FRFs of ``design`` are identified on: tangent for tangent track, the full
    circular curve (radius, cant) for the curve classes."""
    if design.curvature_class == "tangent":
        return TrackDesign("tangent", length_m)
    return TrackDesign("curve", length_m, design.radius_m, design.cant_mm)


def excitation(channel: int, length_m: float, step_m: float, seed: int,
               rms_mm: float = IDENT_RMS_MM, band_m=IDENT_BAND_M) -> np.ndarray:
    """(4, N + 1) mm: a random-phase multisine in ``channel`` only (the others zero), of rms
    ``rms_mm``, with a power spectrum falling as 1 / (Omega^2 + Omega_0^2) (Omega_0 the band's
    longest wavelength; red like measured track, with more of the short wavelengths than the
    German spectra's Omega^-4 so that every frequency the indicators pass is excited), on the
    wavelengths of ``band_m``."""
    n = int(round(length_m / step_m)) + 1
    g = rng(seed, "linear_model", channel)
    omega = 2.0 * np.pi * scipy.fft.rfftfreq(n, step_m)
    lo, hi = (2.0 * np.pi / float(b) for b in sorted(band_m, reverse=True))
    amp = np.where((omega >= lo) & (omega <= hi), 1.0 / np.sqrt(omega**2 + lo**2), 0.0)
    wave = scipy.fft.irfft(amp * np.exp(2j * np.pi * g.random(omega.size)), n=n)
    x = np.zeros((4, n))
    x[channel] = rms_mm * wave / wave.std()
    return x


def identify(vehicle, design: TrackDesign, speed_kmh: float, step_m: float = 0.5,
             min_wavelength_m: float = MIN_WAVELENGTH_M, length_m: float = IDENT_LENGTH_M,
             segment_s: float = IDENT_SEGMENT_S, rms_mm: float = IDENT_RMS_MM,
             band_m=IDENT_BAND_M, seed: int = 0, excitations=None, log=None
             ) -> FrequencyResponse:
    """FRFs of the nonlinear train about ``design``'s identification track (see
    :func:`identification_design`) at ``speed_kmh``: one run per irregularity channel plus one on
    perfect track. ``excitations`` (4 arrays (4, N + 1) mm) replaces the default Gaussian
    inputs of :func:`excitation`."""
    c0 = time.process_time()
    ident = identification_design(design, length_m)
    sim = make_simulator(vehicle, ident, step_m, speed_kmh, min_wavelength_m)
    n = int(round(length_m / step_m)) + 1
    zero = sim.run(np.zeros((4, n)))
    if zero.status == "diverged":
        raise RuntimeError(f"identification: the run on perfect track failed ({zero.reason})")
    fs = zero.fs
    taper = float(sim.vehicle.simulation["taper_m"])
    s_all = np.concatenate([sv for sv, _ in zero.channels.values()])
    table = _track_table(length_m, step_m, s_all.min() - 1.0, s_all.max() + 1.0, taper,
                         min_wavelength_m)
    nperseg = int(round(segment_s * fs))
    outputs = REQUIRED_CHANNELS
    f_hz = None
    H = coh = None
    for c in range(4):
        x = excitations[c] if excitations is not None else excitation(c, length_m, step_m,
                                                                      seed, rms_mm, band_m)
        resp = sim.run(x)
        if resp.status == "diverged":
            raise RuntimeError(f"identification: the run excited in {CHANNELS[c]} failed "
                               f"({resp.reason})")
        if log is not None:
            log.info("identification, %s excited: %s %s", CHANNELS[c], resp.status, resp.reason)
        for k, name in enumerate(outputs):
            s_k, y = resp.channels[name]
            s0, y0 = zero.channels[name]
            m = min(len(y), len(y0))
            keep = (s_k[:m] >= 0.0) & (s_k[:m] <= length_m)  # where the track is excited
            u = seen_channels(table, x, s_k[:m])[c][keep]
            dy = (y[:m] - y0[:m])[keep]
            seg = min(nperseg, len(u))
            f, pxy = signal.csd(u, dy, fs=fs, nperseg=seg, noverlap=3 * seg // 4)
            _, pxx = signal.welch(u, fs=fs, nperseg=seg, noverlap=3 * seg // 4)
            _, cxy = signal.coherence(u, dy, fs=fs, nperseg=seg, noverlap=3 * seg // 4)
            if H is None:
                f_hz = f
                H = np.zeros((len(outputs), 4, len(f)), complex)
                coh = np.zeros((len(outputs), 4, len(f)))
            with np.errstate(invalid="ignore", divide="ignore"):
                H[k, c] = np.where(pxx > 0, pxy / pxx, 0.0)
            coh[k, c] = cxy
    # plain Python numbers, for the file's JSON
    settings = dict(length_m=float(length_m), segment_s=float(segment_s), rms_mm=float(rms_mm),
                    band_m=[float(b) for b in band_m], seed=int(seed), step_m=float(step_m),
                    min_wavelength_m=float(min_wavelength_m))
    design_rec = dict(curvature_class=ident.curvature_class, radius_m=float(ident.radius_m),
                      cant_mm=float(ident.cant_mm))
    return FrequencyResponse(f_hz, H, tuple(outputs), float(speed_kmh), design_rec, settings,
                             coh, time.process_time() - c0)


class LinearTrainModel:
    """The fast model of one stretch design: the perfect-track response of the nonlinear train
    on that design (one run) plus the FRFs' response to a realization.

    ``baseline``: the simulator's response on the design with zero irregularities (its channel
    positions are the model's output grid); ``frf``: :func:`identify`'s result."""

    def __init__(self, frf: FrequencyResponse, baseline, length_m: float, step_m: float,
                 taper_m: float, min_wavelength_m: float = MIN_WAVELENGTH_M,
                 indicator_settings=None):
        missing = [k for k in frf.outputs if k not in baseline.channels]
        if missing:
            raise DataError(f"linear model: the baseline lacks channel(s) {', '.join(missing)}")
        self.frf, self.baseline = frf, baseline
        self.length_m, self.step_m = float(length_m), float(step_m)
        self.fs = float(baseline.fs)
        self.indicator_settings = indicator_settings
        s_all = np.concatenate([baseline.channels[k][0] for k in frf.outputs])
        self.table = _track_table(self.length_m, self.step_m, s_all.min() - 1.0,
                                  s_all.max() + 1.0, taper_m, min_wavelength_m)
        n = max(len(baseline.channels[k][0]) for k in frf.outputs)
        self.n_fft = scipy.fft.next_fast_len(2 * n)
        self.Hf = frf.at(scipy.fft.rfftfreq(self.n_fft, 1.0 / self.fs))  # (n_out, 4, n_f)

    @classmethod
    def for_design(cls, vehicle, design: TrackDesign, speed_kmh: float, frf: FrequencyResponse,
                   step_m: float = 0.5, min_wavelength_m: float = MIN_WAVELENGTH_M,
                   indicator_settings=None) -> LinearTrainModel:
        """Build the perfect-track baseline of ``design`` with the nonlinear train (one run)."""
        sim = make_simulator(vehicle, design, step_m, speed_kmh, min_wavelength_m,
                             indicator_settings)
        n = int(round(design.length_m / step_m)) + 1
        base = sim.run(np.zeros((4, n)))
        if base.status == "diverged":
            raise RuntimeError(f"linear model: the perfect-track run failed ({base.reason})")
        return cls(frf, base, design.length_m, step_m, float(sim.vehicle.simulation["taper_m"]),
                   min_wavelength_m, indicator_settings)

    def response(self, irregularities_mm) -> LinearResponse:
        """The linear model's raw response to one realization ((4, N + 1) mm)."""
        channels = {}
        self.table.set_irregularities(irregularities_mm)
        for k, name in enumerate(self.frf.outputs):
            s_k, y0 = self.baseline.channels[name]
            x = seen_channels(self.table, None, s_k)
            X = scipy.fft.rfft(x, n=self.n_fft, axis=-1)
            y = scipy.fft.irfft((self.Hf[k] * X).sum(axis=0), n=self.n_fft)[: len(s_k)]
            channels[name] = (s_k, y0 + y)
        return LinearResponse(self.fs, self.baseline.t, channels)

    def indicators(self, irregularities_mm) -> np.ndarray:
        """c_1..c_9 (SI) of one realization."""
        raw = self.response(irregularities_mm)
        return np.asarray(compute_indicators(raw, self.length_m, self.indicator_settings).c)

    def indicators_many(self, tracks) -> np.ndarray:
        """(n, 9) c_1..c_9 of many realizations."""
        return np.array([self.indicators(x) for x in tracks])
