"""The fast linear train model against the nonlinear one on a closed-form case: a single
sinusoid per channel at small amplitude, where the steady response is a sinusoid of the same
frequency whose amplitude and phase are the FRF's."""

from __future__ import annotations

import numpy as np
import pytest

from trackuq.dynamics import linear_model
from trackuq.dynamics.monte_carlo import make_simulator
from trackuq.vehicle import TrackDesign, load_vehicle

VEHICLE = "config/vehicles/tgv_4car.yaml"
L = 500.0
STEP = 0.5
#: lateral 40 m (2.1 Hz at 300 km/h), vertical 30 m (2.8 Hz): in both accelerometer bands
WAVES = {0: 40.0, 1: 30.0}
AMPLITUDE_MM = 0.5


def lock_in(s, y, wavelength):
    """Complex amplitude of y at the spatial frequency 1 / wavelength (least squares on
    cos, sin and a constant) over the steady part of the stretch."""
    sel = (s > 100.0) & (s < L - 50.0)
    k = 2 * np.pi / wavelength
    a = np.column_stack([np.cos(k * s[sel]), np.sin(k * s[sel]), np.ones(sel.sum())])
    coef = np.linalg.lstsq(a, y[sel], rcond=None)[0]
    return coef[0] - 1j * coef[1]


@pytest.mark.slow
def test_sinusoid_amplitude_and_phase_of_bogie_and_carbody_accelerations():
    """Lateral and vertical sinusoids of 0.5 mm: the bogie-1 lateral and vertical and the
    coach-2 lateral accelerations of the linear model (identified on random multisines, not on
    sinusoids) within 5 % in amplitude and 0.05 rad in phase of the nonlinear train's.

    The train runs on the cone law here, whose contact is linear at small amplitude: that is
    the closed form the FRF machinery must reproduce. On the S1002/UIC60 profiles at the
    nominal 1435 mm gauge the wheels touch at two points near the centre and the lateral
    response depends on the amplitude (docs/validation.md, "Whole line and screening"): the
    screening margins measured on realistic tracks cover that, this test does not.

    Broken once: with the FRF's phase dropped (|H| instead of H) the phases were off by
    0.3-3 rad and the test failed."""
    veh = load_vehicle(VEHICLE, {"contact": {"geometry": "cone"}})
    design = TrackDesign("tangent", L)
    frf = linear_model.identify(veh, design, 300.0, STEP, length_m=1000.0, segment_s=5.12,
                                rms_mm=AMPLITUDE_MM)
    model = linear_model.LinearTrainModel.for_design(veh, design, 300.0, frf, STEP)
    sim = make_simulator(veh, design, STEP, 300.0)
    s = np.arange(0.0, L + 1e-9, STEP)
    x = np.zeros((4, s.size))
    for ch, wave in WAVES.items():
        x[ch] = AMPLITUDE_MM * np.sin(2 * np.pi * s / wave + 0.3 * ch)
    full = sim.run(x)
    lin = model.response(x)
    checks = [("bogie1_lat_acc", 0), ("coach2_lat_acc", 0), ("bogie1_vert_acc", 1)]
    for name, ch in checks:
        sf, yf = full.channels[name]
        sl, yl = lin.channels[name]
        af, al = lock_in(sf, yf, WAVES[ch]), lock_in(sl, yl, WAVES[ch])
        assert abs(al) == pytest.approx(abs(af), rel=0.05), name
        assert abs(np.angle(al / af)) < 0.05, name


def test_frequency_response_file_round_trip_of_a_tangent(tmp_path):
    """A tangent's identification design has an infinite radius and the grid step may come as
    a NumPy scalar; both are read back. Broken once: stored as a Python repr and read with
    ast.literal_eval, 'inf' made the tangent's file unreadable and this test failed."""
    design = {"curvature_class": "tangent", "radius_m": float("inf"), "cant_mm": 0.0}
    frf = linear_model.FrequencyResponse(
        np.arange(3.0), np.ones((1, 4, 3), complex), ("bogie1_lat",), 300.0, design,
        {"step_m": float(np.float64(0.5))}, np.ones((1, 4, 3)), 1.0)
    frf.save(tmp_path / "frf.npz")
    back = linear_model.FrequencyResponse.load(tmp_path / "frf.npz")
    assert back.design == design and back.settings == {"step_m": 0.5}
    np.testing.assert_array_equal(back.H, frf.H)
