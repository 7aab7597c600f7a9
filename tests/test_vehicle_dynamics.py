"""Dynamic checks of the train model against closed forms: Klingel's wavelength of a free
wheelset (cone and real profiles), car-body bounce and pitch, quasi-static curving, the
transition classes, the mirror image of a curve, the secondary bumpstops at the balancing
speed of a tight curve, and the start at rest on perfect track. Each can fail."""

from __future__ import annotations

import numpy as np
import pytest

from trackuq.dynamics.indicators import REQUIRED_CHANNELS
from trackuq.dynamics.monte_carlo import make_simulator
from trackuq.vehicle import TrackDesign, TrainSimulator, load_vehicle
from trackuq.vehicle.consist import G
from trackuq.vehicle.model import TrainModel
from trackuq.vehicle.track import RAIL_BASE_M, RailTable

VEHICLE = "config/vehicles/tgv_4car.yaml"


@pytest.fixture(scope="module")
def veh():
    return load_vehicle(VEHICLE)


def smooth_rails():
    rails = RailTable(10.0, 0.5, -10.0, 10.0, 5.0)
    rails.set_irregularities(np.zeros((4, 21)))
    return rails


def crossings(t, y):
    y = y - y.mean()
    i = np.where((y[:-1] < 0) & (y[1:] >= 0))[0]
    return t[i] - y[i] * (t[i + 1] - t[i]) / (y[i + 1] - y[i])


def free_wheelset_wavelength(veh, amplitude_m, V=20.0, cycles=2.2):
    lam = veh.contact["cone"]["conicity"]
    L_k = 2 * np.pi * np.sqrt(veh.r0 * veh.b / lam)
    m = TrainModel(veh, TrackDesign("tangent", 10.0), smooth_rails(), V, 6.25e-4, s_front0=-500.0,
                   initial={"wheelset_1": {"displacement": [0.0, amplitude_m, 0.0]}},
                   only_wheelset=1, extra_sensors=(("pos", "wheelset_1", "Displacement"),),
                   track_model="rigid")
    m.solve(cycles * L_k / V)
    d = m.sensor("pos")
    xc = crossings(d[:, 0], d[:, 2]) * V
    assert len(xc) >= 2
    return np.diff(xc).mean(), L_k


def test_free_wheelset_klingel_wavelength_on_a_cone():
    """A coned free wheelset (conicity 0.15) at 20 m/s rolls in Klingel's sinusoid,
    L = 2 pi sqrt(r0 b / lambda). (On the real profiles the wavelength is not Klingel's with the
    EN 15302 conicity: that conicity comes from rigid contact, while the elastic model shares
    the load between the two tread points of S1002 near the centre, whose rolling radii the
    rigid solution switches between; measured 13.6 m at 3 mm against Klingel's 9.6 m.)"""
    veh = load_vehicle(VEHICLE, {"contact": {"geometry": "cone"}})
    L, L_k = free_wheelset_wavelength(veh, 0.001)
    assert L == pytest.approx(L_k, rel=0.02)


@pytest.mark.parametrize("car", ["power_car_1", "trailer_2"])
def test_carbody_bounce_and_pitch_frequencies(veh, car):
    freqs = {}
    for mode, init in (("bounce", {"velocity": [0, 0, 0.05]}),
                       ("pitch", {"angular_velocity": [0, 0.01, 0]})):
        m = TrainModel(veh, TrackDesign("tangent", 10.0), smooth_rails(), 300 / 3.6, 2.5e-3,
                       s_front0=-1e4, initial={car: init},
                       extra_sensors=(("d", car, "Displacement"), ("r", car, "Rotation")))
        m.solve(4.0)
        d, r = m.sensor("d"), m.sensor("r")
        sig = d[:, 3] if mode == "bounce" else r[:, 2]
        freqs[mode] = 1.0 / np.diff(crossings(d[:, 0], sig)).mean()
        assert 0.6 <= freqs[mode] <= 1.6, (car, mode, freqs[mode])
    if car == "power_car_1":
        # independent estimate: car body on primary and secondary springs in series, rigid frames
        p = veh.bogies[0].params
        k_sec, k_pri = 2 * p["secondary"]["k_xyz"][2], 4 * p["primary"]["k_xyz"][2]   # per bogie
        k_b = 1.0 / (1.0 / k_sec + 1.0 / k_pri)
        body = veh.body(car)
        half = veh.cars[0].front["dx_m"]
        f_bounce = np.sqrt(2 * k_b / body.mass) / (2 * np.pi)
        f_pitch = np.sqrt(2 * k_b * half ** 2 / body.inertia[1]) / (2 * np.pi)
        assert freqs["bounce"] == pytest.approx(f_bounce, rel=0.06)
        assert freqs["pitch"] == pytest.approx(f_pitch, rel=0.06)


def test_quasi_static_curving_with_cant_deficiency(veh):
    """Steady curve R = 5000 m, cant 120 mm at 300 km/h (a_y = -0.60 m/s^2 in the track plane):
    the sum of the lateral wheel forces carries the train's centrifugal-minus-cant load, the
    Jacobs bogie 5 its statically determinate share, its straight frame keeps its wheelsets near
    the mandatory relative yaw -2 kappa a, and the wheel-load difference closes
    the roll-moment balance about the rail level."""
    design = TrackDesign("curve", length_m=50.0, radius_m=5000.0, cant_mm=120.0)
    sensors = tuple((b.name, b.name, "Displacement") for b in veh.bodies)
    sensors += tuple((n + "_rot", n, "Rotation") for n in ("wheelset_9", "wheelset_10"))
    sim = TrainSimulator(veh, design, step_m=0.5, extra_sensors=sensors)
    raw = sim.run(np.zeros((4, 101)))
    assert raw.status == "ok"
    _, w = sim.model.wheel_forces()
    _, ay, az = design.curve_accelerations(np.zeros(1), sim.V)
    ay, az = float(ay[0]), float(az[0])
    assert ay == pytest.approx(G * 0.12 / RAIL_BASE_M - (300 / 3.6) ** 2 / 5000.0, rel=0.01)
    y_sum = -w[:, :, :, 1].sum(axis=(1, 2)).mean()
    assert y_sum == pytest.approx(veh.total_mass * ay, rel=0.05)
    # bogie 5 (wheelsets 9, 10) carries half of trailer 2 and, through the articulation, the
    # front end of trailer 3: the shares of the static loads
    share5 = 2 * (veh.wheel_load[8] + veh.wheel_load[9]) / G * ay
    assert -w[:, 8:10, :, 1].sum(axis=(1, 2)).mean() == pytest.approx(share5, rel=0.15)
    # a straight bogie frame in the curve: in the unrolled frame two parallel wheelsets differ in
    # yaw by -2 kappa a (rigid primary) and radially steered ones by 0; the primary lets the
    # creep forces steer them part of the way
    a = veh.bogies[4].params["half_wheelbase_m"]
    yaw = {n: sim.model.sensor(n + "_rot")[:, 3].mean() for n in ("wheelset_9", "wheelset_10")}
    assert -2 * a / 5000.0 < yaw["wheelset_9"] - yaw["wheelset_10"] < -0.3 * 2 * a / 5000.0
    disp = {b.name: sim.model.sensor(b.name)[:, 1:].mean(axis=0) for b in veh.bodies}
    Q = w[:, :, :, 2].mean(axis=0)               # (nW, 2)
    rhs = sum(b.mass * ((b.z + disp[b.name][2]) * ay + disp[b.name][1] * (G - az))
              for b in veh.bodies)
    rhs -= sum(disp[f"wheelset_{i + 1}"][1] * Q[i].sum() for i in range(Q.shape[0]))
    dq = (Q[:, 0] - Q[:, 1]).sum()
    assert dq * veh.b == pytest.approx(rhs, rel=0.15)
    assert dq < 0          # outer (right) wheels loaded in a left-hand curve


@pytest.mark.slow
def test_transition_classes_run_and_differ(veh):
    """Entrance: tangent before, the full curve's lateral force after; exit: the reverse. The
    reference is the steady-curve value of the same wheelset (the car-body sway lags inside a
    200 m transition at 300 km/h, so the check is made before and after it)."""
    res = {}
    for cls in ("curve", "curve_entrance", "curve_exit"):
        d = TrackDesign(cls, length_m=200.0, radius_m=5000.0, cant_mm=120.0)
        raw = TrainSimulator(veh, d, step_m=0.5).run(np.zeros((4, 401)))
        assert raw.status == "ok"
        s, y = raw.channels["ws1_Y_L"]
        ysum = y + raw.channels["ws1_Y_R"][1]
        res[cls] = (ysum[(s > -30) & (s < -10)].mean(), ysum[s > s[-1] - 10].mean())
    full = res["curve"][0]
    assert full < -3000.0 and res["curve"][1] == pytest.approx(full, rel=0.02)
    ent, ext = res["curve_entrance"], res["curve_exit"]
    assert abs(ent[0]) < 0.05 * abs(full) and ent[1] == pytest.approx(full, rel=0.35)
    assert ext[0] == pytest.approx(full, rel=0.05) and abs(ext[1]) < 0.3 * abs(full)


def test_right_hand_curve_mirrors_left_hand_curve(veh):
    out = {}
    for R in (5000.0, -5000.0):
        d = TrackDesign("curve", length_m=20.0, radius_m=R, cant_mm=120.0)
        raw = TrainSimulator(veh, d, step_m=0.5).run(np.zeros((4, 41)))
        out[R] = {k: v.mean() for k, (_, v) in raw.channels.items()}
    left, right = out[5000.0], out[-5000.0]
    assert left["ws9_Y_L"] + left["ws9_Y_R"] == pytest.approx(
        -(right["ws9_Y_L"] + right["ws9_Y_R"]), rel=0.02)
    assert left["ws10_Q_R"] == pytest.approx(right["ws10_Q_L"], rel=0.005)
    assert left["ws10_Q_L"] == pytest.approx(right["ws10_Q_R"], rel=0.005)


def test_no_bumpstop_force_at_the_balancing_speed_of_a_1000_m_curve(veh):
    """R = 1000 m, 150 mm cant, at the balancing speed (113 km/h, no cant deficiency): the car
    bodies sit over their bogies, so the secondary lateral bumpstops (40 mm gap) carry nothing,
    although a straight trailer body's chord lies 44 mm inside the curve at mid-length."""
    R, cant = 1000.0, 150.0
    v_bal = np.sqrt(G * R * np.tan(np.arcsin(cant * 1e-3 / RAIL_BASE_M))) * 3.6
    assert v_bal == pytest.approx(113.0, abs=0.5)
    sim = TrainSimulator(veh, TrackDesign("curve", 50.0, R, cant), step_m=0.5, speed_kmh=v_bal,
                         record_bumpstops=True)
    raw = sim.run(np.zeros((4, 101)))
    assert raw.status == "ok"
    f = sim.model.bumpstop_forces()
    assert f.shape[1] == 2 * len(veh.bogies)
    assert np.abs(f).max() == 0.0


def test_channels_are_the_callers(veh):
    sim = make_simulator(veh, TrackDesign("tangent", 20.0), 0.5, 300.0)
    raw = sim.run(np.zeros((4, 41)), t_end=0.3)
    assert set(raw.channels) == set(REQUIRED_CHANNELS)
    with pytest.raises(ValueError, match="ws99"):
        TrainSimulator(veh, TrackDesign("tangent", 20.0), channels=("ws99_Y_L",))


def test_the_train_starts_at_rest_on_perfect_track(veh):
    """The reference state is the static equilibrium on tangent track, the wheelsets' spin at
    their free-rolling rate on the profiles (not V / r0): over the first second on perfect
    track at 300 km/h every accelerometer stays below 0.05 m/s^2 and the wheel loads within
    1 % of their static values (a spin started at V / r0 spun up with 0.24 m/s^2 on bogie 1)."""
    sim = make_simulator(veh, TrackDesign("tangent", 500.0), 0.5, 300.0)
    sim.rails.set_irregularities(np.zeros((4, 1001)))
    m = sim.model
    m.solve(1.0)
    for key in m.sensors:
        if not key.endswith("__rotation"):
            assert np.abs(m.sensor(key)[:, 1:]).max() < 0.05, key
    _, wf = m.wheel_forces()
    Q = wf[:, :, :, 2]
    Q0 = veh.wheel_load[np.array(m.ws_numbers) - 1][None, :, None]
    assert np.abs(Q / Q0 - 1.0).max() < 0.01
