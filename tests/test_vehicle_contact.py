"""The wheel-rail contact forces of one wheelset against independent references: the linear
creep-force coefficients of a coned wheelset (Wickens; Garg & Dukkipati, *Dynamics of railway
vehicle systems*, 1984, ch. 5), the spin force of CONTACT's Manchester benchmark case A-2.2,
and free rolling (no braking creep) at a lateral offset. Each drives the numba kernel directly,
so it is cheap, and fails when a sign or a factor of the creep law is broken."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve

from trackuq.vehicle import contact as C
from trackuq.vehicle.contact_zones import zone_table_from_cone, zone_table_from_profiles

R0, B, V = 0.46, 0.75, 50.0
MU = 0.3


def kernel_args(table, wheel_load_n, speed=V, mu=MU):
    """Arguments of contact_forces for one wheelset on rigid, perfect rails, preloaded to its
    static wheel load at the centred position."""
    H0, dv0 = C.static_penetration(table, wheel_load_n)
    prm = C.param_vector(speed, R0, B, mu, 0.0, 0.0, 0.0, 0.0, False, False, B, table, H0,
                         -100.0, 1.0, spin="quasi_static")
    tab = np.ascontiguousarray(table.data.copy())
    return [np.zeros(1), np.array([R0]), np.zeros((4, 4, 400)), prm, np.array([dv0]), tab,
            np.zeros(1), np.zeros((1, 6)), np.zeros(6), np.zeros((1, 2, 3)),
            np.zeros((1, 2, tab.shape[0]))]


def state(y=0.0, z=0.0, phi=0.0, psi=0.0):
    q = np.array([0.0, y, z, phi, 0.0, psi])
    qt = np.array([V, 0.0, 0.0, 0.0, 0.0, 0.0])
    return q, qt


def forces(args, q, qt):
    g = C.contact_forces(q.copy(), qt.copy(), *args)
    return g.copy(), args[9].copy(), args[10].copy()


def jacobians(args, q, qt):
    """dF/dq and dF/dqt (6 x 6) of the wheelset's generalized forces."""
    out = np.zeros((36, 3))
    blocks = []
    for fq, fqt in ((1.0, 0.0), (0.0, 1.0)):
        C.contact_jacobian(q.copy(), qt.copy(), *args, fq, fqt, out)
        J = np.zeros((6, 6))
        J[out[:, 0].astype(int), out[:, 1].astype(int)] = -out[:, 2]   # out holds -dF
        blocks.append(J)
    return blocks


def active_points(table, normal):
    """Per contact point (wheel, zone): N and the table fields at the centred position."""
    d = table.at(0.0)
    pts = []
    for side in range(2):
        for z in np.flatnonzero(normal[0, side] > 0):
            N = normal[0, side, z]
            p23 = N ** (2 / 3)
            pts.append(dict(N=N, gamma=d["gamma"][z], arm=B + d["wheel_y"][z], r=d["radius"][z],
                            f11=d["k11"][z] * p23, f22=d["k22"][z] * p23, f23=d["k23"][z] * N,
                            f33=d["k33"][z] * p23 * p23))
    return pts


@pytest.mark.parametrize("geometry", ["cone", "profiles"])
def test_linear_creep_coefficients_of_a_wheelset(geometry):
    """Centred wheelset at 80 kN per wheel: the Jacobian of the kernel equals the textbook
    linear wheelset forces built from the same creep coefficients f11, f22, f23 (Kalker's law
    F_y = -f22 xi_y - f23 phi, M_z = f23 xi_y - f33 phi, lateral creepage xi_y = y'/V - psi,
    longitudinal xi_x = -/+ (psi' b / V + lambda y / r0), spin phi = psi'/V -/+ delta/r0).
    Friction is raised so that no force saturates (the spin of the contact angle alone puts the
    coned tread at a third of mu N). The spin terms are checked on the cone: the two tread
    points of the centred S1002 wheel roll on radii 0.4 mm apart and carry opposite
    longitudinal creep forces of several kN, which couple the yaw rate into the lateral force
    through the saturation law."""
    lam = 0.15
    table = (zone_table_from_cone(lam, 0.0065, 70.0) if geometry == "cone"
             else zone_table_from_profiles(gauge_mm=1437.0))
    args = kernel_args(table, 80e3, mu=50.0)
    q, qt = state()
    _, _, normal = forces(args, q, qt)
    pts = active_points(table, normal)
    assert len(pts) >= 2
    Kq, Kv = jacobians(args, q, qt)
    c2 = sum(p["f22"] * np.cos(p["gamma"]) ** 2 for p in pts)
    c23 = sum(p["f23"] * np.cos(p["gamma"]) ** 2 for p in pts)
    c11 = sum(p["f11"] * p["arm"] ** 2 for p in pts)
    assert Kv[1, 1] == pytest.approx(-c2 / V, rel=0.02)          # dF_y/dy' = -2 f22 / V
    assert Kq[1, 5] == pytest.approx(c2, rel=0.02)               # dF_y/dpsi = +2 f22
    assert Kv[5, 5] == pytest.approx(-c11 / V, rel=0.03)         # dM_z/dpsi' = -2 f11 b^2 / V
    if geometry == "cone":
        # spin (Kalker's sign convention): a yaw rate gives the spin creepage psi'/V
        assert Kv[1, 5] == pytest.approx(-c23 / V, rel=0.01)     # dF_y/dpsi' = -2 f23 / V
        assert Kv[5, 1] == pytest.approx(c23 / V, rel=0.01)      # dM_z/dy' = +2 f23 / V
        # guidance: a lateral shift y makes the rolling radii differ by 2 lambda y, and the
        # longitudinal creep forces turn the wheelset back: dM_z/dy = -2 f11 b lambda / r0
        # (without the spin moments, whose difference under the load transfer of a shift at
        # zero roll adds 3 %)
        args[5][:, 8, :] = 0.0
        Kq, _ = jacobians(args, q, qt)
        c1 = sum(p["f11"] * p["arm"] for p in pts)
        assert Kq[5, 1] == pytest.approx(-c1 * lam / R0, rel=0.01)


def test_spin_force_of_the_s1002_tread_against_contact():
    """Manchester benchmark case A-2.2, centred wheelset, 10 kN per wheel, gauge 1435 mm
    (CONTACT's reference output shipped in src/trackuq/data/manchester): the lateral creep force
    of the tread's spin, FS = 253.6 N, opposes the lateral share of the normal force,
    FN sin(delta) = 9997 sin(0.0290) N, in the ratio 0.874. In the linear theory that ratio is
    f23 / (N r), the spin coefficient of the Hertz patch; the model's, on the two tread points
    of the same wheel, must be within 15 % of it. And the kernel's spin force on a single
    tread point (a 1:40 cone) has that sign and that size."""
    ref = 253.6 * np.cos(0.0290) / (9997.0 * np.sin(0.0290))
    d = zone_table_from_profiles(gauge_mm=1435.0).at(0.0)
    tread = d["H"] > d["H"].max() - 1e-4
    assert tread.sum() == 2
    np.testing.assert_allclose(d["k23"][tread] / d["radius"][tread], ref, rtol=0.15)
    cone = zone_table_from_cone(0.025, 0.0065, 70.0)
    args = kernel_args(cone, 10e3, speed=2.0)
    q, qt = state()
    qt[0] = 2.0
    _, wheel, normal = forces(args, q, qt)
    fy_with = wheel[0, 0, 1]
    args[5][:, 7, :] = 0.0                          # no spin coefficient k23
    _, wheel, _ = forces(args, q, qt)
    fy_without = wheel[0, 0, 1]
    assert fy_without < 0.0                         # the normal force pushes the left wheel inwards
    k23_r = cone.at(0.0)["k23"][0] / R0
    assert -(fy_with - fy_without) / fy_without == pytest.approx(k23_r, rel=0.03)


def offset_equilibrium(Q, y):
    """Kernel arguments and the state of a wheelset on S1002/UIC60 at lateral offset y with
    its rise and roll at their equilibrium under the axle load 2 Q (quasi-static spin)."""
    args = kernel_args(zone_table_from_profiles(gauge_mm=1437.0), Q)

    def residual(x):
        q, qt = state(y=y, z=x[0], phi=x[1])
        g, _, _ = forces(args, q, qt)
        return [(g[2] - 2 * Q) / Q, g[3] / (Q * B)]

    z, phi = fsolve(residual, [0.0, 0.0], xtol=1e-12)
    q, qt = state(y=y, z=z, phi=phi)
    return args, q, qt


def test_free_rolling_at_a_steady_lateral_offset():
    """A wheelset 3 mm off centre on S1002/UIC60 (both wheels loaded, roll and rise at their
    equilibrium): the spin from the axle-torque balance leaves no net longitudinal force,
    although each wheel carries the longitudinal creep force of its rolling radius."""
    Q = 80e3
    args, q, qt = offset_equilibrium(Q, 0.003)
    _, wheel, normal = forces(args, q, qt)
    fx = wheel[0, :, 0]
    assert (normal[0].sum(axis=1) > 0.5 * Q).all()
    assert min(abs(fx)) > 300.0                     # a yaw couple from the radius difference
    assert abs(fx.sum()) < 0.02 * max(abs(fx))
    # the nominal spin V / r0 instead would brake the wheelset through the mean radius change
    args[3][16] = 0.0
    _, wheel, _ = forces(args, q, qt)
    assert abs(wheel[0, :, 0].sum()) > 10 * abs(fx.sum())


def test_spin_degree_of_freedom_rolls_freely_where_its_axle_torque_vanishes():
    """The spin as a degree of freedom (``spin: dof``): the kernel gives the contacts' torque
    about the axle as the spin coordinate's generalized force. At the same 3 mm offset it is a
    braking torque at the nominal spin V / r0, and where it vanishes (the steady spin) the
    longitudinal forces cancel as with the quasi-static spin, whose longitudinal forces it
    reproduces."""
    Q = 80e3
    args, q, qt = offset_equilibrium(Q, 0.003)
    _, wheel_qs, _ = forces(args, q, qt)
    args[3][16] = C.SPIN_DOF
    args[8] = np.zeros(7)

    def torque(spin_rate):
        g = C.contact_forces(np.append(q, 0.0), np.append(qt, spin_rate), *args)
        return g[6], args[9][0, :, 0].copy()

    t0, fx0 = torque(0.0)
    assert abs(fx0.sum()) > 300.0                   # nominal spin: a braking creep ...
    assert abs(t0) > 0.3 * R0 * abs(fx0.sum())      # ... and its torque about the axle
    w = brentq(lambda s: torque(s)[0], -5.0, 5.0, xtol=1e-12)
    t, fx = torque(w)
    assert abs(t) < 1e-3 * abs(t0)
    assert abs(fx.sum()) < 0.02 * max(abs(fx))
    np.testing.assert_allclose(fx, wheel_qs[0, :, 0], rtol=1e-3)
