"""The linear suspension element against Exudyn's own (geometrically exact) connectors.

Two free rigid bodies joined by the element types the train uses (a preloaded Cartesian
spring-damper with lever arms, a preloaded axial spring-damper, a roll spring): Exudyn's
linearisation of the connector model about a displaced, rotated state and the generalized forces
there must equal those of :class:`LinearSuspension` to first order; the bumpstops' kinematics
must equal the connector's marker displacement."""

import exudyn as exu
import numpy as np
import pytest
from exudyn.itemInterface import ObjectGenericODE2
from exudyn.utilities import RigidBodyInertia

from trackuq.vehicle.assembly import sparse_matrix as _sparse
from trackuq.vehicle.suspension import (
    LinearSuspension,
    bumpstop_forces,
    bumpstop_row,
    relative_displacement_map,
)

POS = {"A": np.array([10.0, 0.2, 0.6]), "B": np.array([12.0, -0.1, 1.8])}
D_AB = POS["B"] - POS["A"]
# a Cartesian spring-damper with general lever arms, no preload ...
PA, PB = np.array([0.9, 0.7, 0.5]), np.array([-1.1, 0.8, -0.7])
K3, C3 = np.array([2.0e5, 3.0e5, 9.0e5]), np.array([1.0e4, 2.0e4, 3.0e4])
OFFSET = (POS["B"] + PB) - (POS["A"] + PA)
# ... one preloaded by 36 kN along z on points above and below the centres (the preload's lever
# arms turn with the bodies: geometric stiffness, no static moment) ...
PA2, PB2 = np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, -0.5])
OFFSET2 = D_AB + PB2 - PA2 - np.array([0.0, 0.0, 0.04])
# ... an axial column through both centres, compressed by 20 kN, and a roll spring
QA, QB = 0.25 * D_AB, -0.25 * D_AB
K_AX, C_AX = 4.0e5, 5.0e3
L0_AX = 0.5 * np.linalg.norm(D_AB) + 0.05
K_ROLL = 3.0e6


def _system(linear: bool):
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    body = {}
    for n, p in POS.items():
        body[n] = mbs.CreateRigidBody(
            inertia=RigidBodyInertia(mass=1000.0, inertiaTensor=np.diag([500.0, 600.0, 700.0])),
            referencePosition=list(p), nodeType=exu.NodeType.RotationRxyz, show=False)
    if linear:
        lin = LinearSuspension(POS)
        lin.cartesian("A", "B", PA, PB, K3, C3, OFFSET)
        lin.cartesian("A", "B", PA2, PB2, K3, C3, OFFSET2)
        lin.axial("A", "B", QA, QB, K_AX, C_AX, L0_AX)
        lin.roll("A", "B", K_ROLL)
        (K, D, _, f), = lin.pairs.values()
        nodes = [mbs.GetObject(body[n])["nodeNumber"] for n in "AB"]
        mbs.AddObject(ObjectGenericODE2(nodeNumbers=nodes, stiffnessMatrix=_sparse(K),
                                        dampingMatrix=_sparse(D), forceVector=f.tolist()))
    else:
        ids = [body["A"], body["B"]]
        mbs.CreateCartesianSpringDamper(itemNumbers=ids, localPosition0=list(PA),
                                        localPosition1=list(PB), stiffness=list(K3),
                                        damping=list(C3), offset=list(OFFSET), show=False)
        mbs.CreateCartesianSpringDamper(itemNumbers=ids, localPosition0=list(PA2),
                                        localPosition1=list(PB2), stiffness=list(K3),
                                        damping=list(C3), offset=list(OFFSET2), show=False)
        mbs.CreateSpringDamper(itemNumbers=ids, localPosition0=list(QA), localPosition1=list(QB),
                               referenceLength=L0_AX, stiffness=K_AX, damping=C_AX, show=False)
        Kr = np.zeros((6, 6))
        Kr[3, 3] = K_ROLL
        mbs.CreateRigidBodySpringDamper(itemNumbers=ids, localPosition0=[0.0, 0.0, 0.0],
                                        localPosition1=list(POS["A"] - POS["B"]), stiffness=Kr,
                                        damping=np.zeros((6, 6)), useIntrinsicFormulation=False,
                                        show=False)
    mbs.Assemble()
    return mbs


def _forces(mbs, q, v):
    ss = exu.SimulationSettings()
    ss.solution.file.write = False
    solver = exu.MainSolverImplicitSecondOrder()
    solver.InitializeSolver(mbs, ss)
    mbs.systemData.SetODE2Coordinates(list(q))
    mbs.systemData.SetODE2Coordinates_t(list(v))
    solver.ComputeODE2RHS(mbs)
    return np.array(solver.GetSystemResidual())


def test_linearised_connectors_equal_the_linear_element():
    exact, linear = _system(False), _system(True)
    Ke, De = (np.asarray(a) for a in exact.ComputeLinearizedSystem()[1:])
    Kl, Dl = (np.asarray(a) for a in linear.ComputeLinearizedSystem()[1:])
    # gravity is the same in both; the geometric stiffness of the preloads is in Ke
    assert np.abs(Kl - Ke).max() < 1e-6 * np.abs(Ke).max()
    assert np.abs(Dl - De).max() < 1e-6 * np.abs(De).max()


@pytest.mark.parametrize("scale", [1e-3, 3e-3])
def test_forces_at_a_displaced_rotated_state_agree_to_first_order(scale):
    rng = np.random.default_rng(3)
    q = scale * rng.standard_normal(12)
    q[0] += 400.0
    q[6] += 400.0                          # both bodies have run 400 m along the track
    v = scale * rng.standard_normal(12)
    fe, fl = _forces(_system(False), q, v), _forces(_system(True), q, v)
    f0 = _forces(_system(False), np.r_[400.0, np.zeros(5), 400.0, np.zeros(5)], np.zeros(12))
    # first-order agreement: the remainder shrinks with the square of the displacement
    rel = np.abs(fl - fe).max() / np.abs(fe - f0).max()
    assert rel < 30.0 * scale


def test_bumpstop_kinematics_equal_the_connector_markers():
    """The displacement the bumpstops see equals Exudyn's connector displacement (markers on
    the rotated bodies) to first order."""
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ids = [mbs.CreateRigidBody(inertia=RigidBodyInertia(mass=1.0, inertiaTensor=np.eye(3)),
                               referencePosition=list(POS[n]), nodeType=exu.NodeType.RotationRxyz,
                               show=False) for n in "AB"]
    co = mbs.CreateCartesianSpringDamper(itemNumbers=ids, localPosition0=list(PA),
                                         localPosition1=list(PB), offset=list(OFFSET2), show=False)
    mbs.Assemble()
    rng = np.random.default_rng(5)
    q = 2e-3 * rng.standard_normal(12)
    mbs.systemData.SetODE2Coordinates(list(q))
    exact = np.array(mbs.GetObjectOutput(co, exu.OutputVariableType.Displacement))
    d0 = (POS["B"] + PB) - (POS["A"] + PA)
    geo = bumpstop_row(0, 6, PA, PB, d0, 1.0, 1.0, 1.0, 1.0)[None, :]
    disp = np.zeros((1, 3))
    bumpstop_forces(q, geo, OFFSET2[None, :].copy(), np.zeros(12), disp)
    assert disp[0] == pytest.approx(exact, abs=4e-5)     # second order: |theta|^2 |p| ~ 2e-5
    assert disp[0] == pytest.approx(d0 + relative_displacement_map(PA, PB) @ q - OFFSET2)


def test_bumpstop_forces_are_dead_zone_springs_in_both_directions_and_one_sided_vertically():
    geo = bumpstop_row(0, 6, PA, PB, np.zeros(3), 0.04, 1.0e6, 0.03, 2.0e6)[None, :]
    gen, disp = np.zeros(12), np.zeros((1, 3))
    for dy, dz, fy, fz in ((0.039, 0.0, 0.0, 0.0), (0.05, 0.0, 1.0e4, 0.0),
                           (-0.05, 0.0, -1.0e4, 0.0), (0.0, -0.04, 0.0, -2.0e4),
                           (0.0, 0.04, 0.0, 0.0)):
        q = np.zeros(12)
        q[7], q[8] = dy, dz                # body B moves
        bumpstop_forces(q, geo, np.zeros((1, 3)), gen, disp)
        # the force on B is minus the spring force f = (0, fy, fz)
        assert gen[7] == pytest.approx(-fy)
        assert gen[8] == pytest.approx(-fz)
        assert gen[1] == pytest.approx(fy)


def test_sampled_wheel_forces_are_those_of_the_accepted_state():
    """The wheel forces are taken from the contact evaluation of Exudyn's last Newton residual;
    they must equal a fresh evaluation at the accepted state, bitwise, on a rough track with
    flange contact and at a step finer than the output period."""
    from trackuq.data.synthetic import reference_spectrum_track
    from trackuq.vehicle import TrackDesign, TrainSimulator, load_vehicle
    veh = load_vehicle("config/vehicles/tgv_4car.yaml")
    irr = reference_spectrum_track("high", 60.0, 1)
    out = {}
    for last in (True, False):
        sim = TrainSimulator(veh, TrackDesign("tangent", 60.0), time_step_s=1.25e-3)
        sim.model.sample_from_last_rhs = last
        sim.run(irr, t_end=2.5)
        out[last] = sim.model.wheel_forces()[1], sim.model.zone_normal_forces()
    assert np.array_equal(out[True][0], out[False][0])
    assert np.array_equal(out[True][1], out[False][1])


def test_contacts_and_bumpstops_in_one_call_equal_the_two_kernels():
    """The force user function's single compiled call (contacts, then the bumpstops of the
    bodies after the contact coordinates) gives bitwise the generalized forces of the contact
    kernel and the bumpstop kernel called one after the other, at a state with wheels in
    contact and bumpstops engaged. Broken once (the bumpstops read from n_c - 6): it failed."""
    from trackuq.vehicle import TrackDesign, TrainSimulator, load_vehicle
    from trackuq.vehicle import contact
    from trackuq.vehicle.assembly import contact_and_bumpstop_forces
    m = TrainSimulator(load_vehicle("config/vehicles/tgv_4car.yaml"),
                       TrackDesign("tangent", 60.0)).model
    n_c, args = m.n_contact_q, m.kernel_args
    n_all = args[8].size
    rng = np.random.default_rng(3)
    q = 1e-4 * rng.standard_normal(n_all)
    qt = 1e-3 * rng.standard_normal(n_c)
    q[n_c + 1::6] = 0.1 * np.sign(rng.standard_normal((n_all - n_c) // 6))   # bodies 0.1 m over
    one = contact_and_bumpstop_forces(q, qt, *args, m.bump_geo, m.bump_offset, m._bump_disp,
                                      n_c).copy()
    two = np.zeros(n_all)
    two[:n_c] = contact.contact_forces(q, qt, *args)[:n_c]
    bumpstop_forces(q[n_c:], m.bump_geo, m.bump_offset, two[n_c:], np.zeros_like(m._bump_disp))
    assert np.any(one[n_c:] != 0.0) and np.any(one[:n_c] != 0.0)
    assert np.array_equal(one, two)
