"""Model assembly of the articulated train: its bodies, suspensions, contacts and curve loads
as Exudyn objects (see :mod:`trackuq.vehicle.model` for the model as a whole)."""

from __future__ import annotations

import exudyn as exu
import numpy as np
from exudyn.itemInterface import NodeGenericODE2, ObjectGenericODE2, SensorNode
from numba import njit

from . import contact as _contact
from .consist import G
from .suspension import BUMP_ROW, LinearSuspension, bumpstop_forces, bumpstop_jacobian, bumpstop_row


def sparse_matrix(M: np.ndarray) -> exu.MatrixContainer:
    """A sparse matrix (triplets of the non-zero entries) for an ObjectGenericODE2."""
    mc = exu.MatrixContainer()
    r, c = np.nonzero(M)
    mc.SetWithSparseMatrixCSR(M.shape[0], M.shape[1], np.column_stack([r, c, M[r, c]]),
                              useDenseMatrix=False)
    return mc


def _diag(values) -> exu.MatrixContainer:
    """A sparse diagonal matrix for an ObjectGenericODE2."""
    mc = exu.MatrixContainer()
    n = len(values)
    mc.SetWithSparseMatrixCSR(n, n, [[i, i, float(v)] for i, v in enumerate(values)],
                              useDenseMatrix=False)
    return mc


def _no_jacobian(n: int):
    """A Jacobian user function adding nothing: Exudyn then assembles an ObjectGenericODE2's
    Jacobian from its stiffness and damping matrices alone, where without one it differentiates
    the object numerically (2 n evaluations of it)."""
    none = np.zeros((0, 3))

    def jacobian_uf(mbs, t, itemNumber, q, q_t, f_q, f_qt):
        mc = exu.MatrixContainer()
        mc.SetWithSparseMatrixCSR(n, n, none, useDenseMatrix=False)
        return mc

    return jacobian_uf


@njit(cache=True)
def contact_and_bumpstop_forces(q, qt, refx, refz, rails, prm, dv0, tab, kappa, ext, gen, wheel,
                                normal, geo, offset, disp, n_c):
    """The force user function's work in one compiled call (each call from Python costs about
    half a microsecond per argument): the contacts into gen[:n_c] (q's first n_c coordinates,
    :func:`trackuq.vehicle.contact.contact_forces`), the bumpstops of the bodies after them into
    gen[n_c:] (:func:`trackuq.vehicle.suspension.bumpstop_forces`)."""
    _contact.contact_forces(q, qt, refx, refz, rails, prm, dv0, tab, kappa, ext, gen, wheel,
                            normal)
    bumpstop_forces(q[n_c:], geo, offset, gen[n_c:], disp)
    return gen


class ModelAssembly:
    """Builds the Exudyn system of a :class:`trackuq.vehicle.model.TrainModel`: bodies,
    linear suspension, contact and bumpstop object, sensors and curve loads."""

    def _bodies(self, bodies, initial):
        """The train's bodies: 6 coordinates each (displacement, small rotations about x, y, z)
        on one node per body, their masses and inertias in one ObjectGenericODE2 with
        a constant diagonal mass matrix and the weights (and curve loads) as its force vector.

        Linear rigid-body dynamics: a train on track turns by milliradians, so the rotation
        parameters' Jacobian is the identity and the gyroscopic terms w x J w (rad/s squared
        times inertia: newton-metres against kilonewton-metres of suspension moments) drop out,
        consistent with the small-angle kinematics of the suspension elements
        (:mod:`trackuq.vehicle.suspension`) and of the contact kernel, which adds the wheelset
        spin's gyroscopic moments itself. Against Exudyn's RigidBody on Rxyz nodes the mass
        matrix is constant (Exudyn assembles it once, not at every Newton iteration) and the
        bodies add nothing to the Jacobian; its agreement with RigidBody objects is in
        docs/validation.md (Train model)."""
        mbs = self.mbs
        self.body_node, self.body_row = {}, {}
        mass = []
        for j, b in enumerate(bodies):
            init = initial.get(b.name, {})
            q0 = np.zeros(6)
            q0[:3] = init.get("displacement", [0.0, 0.0, 0.0])
            v0 = np.concatenate([np.add([self.V, 0.0, 0.0], init.get("velocity", [0, 0, 0])),
                                 init.get("angular_velocity", [0.0, 0.0, 0.0])])
            self.body_node[b.name] = mbs.AddNode(NodeGenericODE2(
                referenceCoordinates=[self.x_shift + b.x, 0.0, b.z, 0.0, 0.0, 0.0],
                initialCoordinates=q0.tolist(), initialCoordinates_t=v0.tolist(),
                numberOfODE2Coordinates=6))
            self.body_row[b.name] = j
            mass += [b.mass] * 3 + [float(v) for v in b.inertia]
        n_q = 6 * len(bodies)
        self.body_force0 = np.zeros(n_q)
        self.body_force0[2::6] = -G * np.array(mass[0::6])
        self.body_object = mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=list(self.body_node.values()), massMatrix=_diag(mass),
            forceVector=self.body_force0.tolist(), jacobianUserFunction=_no_jacobian(n_q)))

    def _add_sensor(self, name, body, variable, position=None):
        """A sensor of a body's node; ``variable``: PointAcceleration (at ``position`` in the
        body), Displacement, Rotation, Velocity, AngularVelocity, Acceleration or
        AngularAcceleration (of its reference point), read back by :meth:`sensor`."""
        kinds = {"Displacement": ("Coordinates", 0), "Rotation": ("Coordinates", 3),
                 "Velocity": ("Coordinates_t", 0), "AngularVelocity": ("Coordinates_t", 3),
                 "Acceleration": ("Coordinates_tt", 0),
                 "AngularAcceleration": ("Coordinates_tt", 3),
                 "PointAcceleration": ("Coordinates_tt", None)}
        if variable not in kinds:
            raise ValueError(
                f"sensor {name!r}: variable {variable!r} is not one of {sorted(kinds)}")
        out, col = kinds[variable]
        number = self.mbs.AddSensor(SensorNode(
            nodeNumber=self.body_node[body], storeInternal=True, writeToFile=False,
            outputVariableType=getattr(exu.OutputVariableType, out)))
        self.sensors[name] = (number, col, None if position is None else np.asarray(position,
                                                                                    float))

    def reassemble(self) -> None:
        """Assemble the system again after items were added to :attr:`mbs` (tests, studies)."""
        self.mbs.Assemble()
        self._set_ltg()

    @property
    def kernel_args(self) -> tuple:
        """The contact kernel's arguments after (q, qt): the arrays the model passes it."""
        return self._args

    def _set_ltg(self):
        mbs = self.mbs
        idx = [mbs.GetNodeODE2Index(n) + k for n in self.ws_nodes for k in range(6)]
        if self.flexible:
            i0 = mbs.GetNodeODE2Index(self.track_node)
            idx += list(range(i0, i0 + 3 * len(self.ws_nodes)))
        if self.spin_dof:
            i0 = mbs.GetNodeODE2Index(self.spin_node)
            idx += list(range(i0, i0 + len(self.ws_nodes)))
        self.ltg = np.array(idx)
        if self.record_bumpstops:
            self.bump_ltg = np.array([mbs.GetNodeODE2Index(n) + k for n in self.bump_nodes
                                      for k in range(6)])

    def _csd(self, b0, b1, lp0, lp1, k, c, off=(0.0, 0.0, 0.0), bumpstops=None, settle=False,
             kin=None):
        """A Cartesian spring-damper (global axes) between two bodies: its linear part goes into
        the train's linear suspension element; ``bumpstops`` (gap_y, k_y, gap_z, k_z) add a row
        to the bumpstop object, whose offset follows the curve so that the bumpstops see the
        displacement relative to the curve (its index is returned)."""
        self._lin.cartesian(b0, b1, lp0, lp1, k, c, off, settle)
        if kin is not None:          # (kx, ky, kz) seen by the curve's kinematic offsets
            self._kin.append((b0, b1, np.array(lp0, float), np.array(lp1, float),
                              *map(float, kin)))
        if bumpstops is None:
            return None
        j = len(self._bump_rows)
        self._bump_rows.append((b0, b1, np.array(lp0, float), np.array(lp1, float),
                                np.array(off, float), tuple(map(float, bumpstops))))
        # its offset follows the curve: the bumpstops see the displacement relative to the curve
        self._offset_elements.append((j, b0, b1, np.array(lp0, float), np.array(lp1, float),
                                      np.array(off, float)))
        return j

    def _bumpstop_setup(self):
        """The bumpstop table of the bodies that carry bumpstops; their forces
        (:func:`trackuq.vehicle.suspension.bumpstop_forces`) join the contact object's user
        function (one Python call per right-hand side for both, see :meth:`_contact`)."""
        names = list(dict.fromkeys(n for row in self._bump_rows for n in row[:2]))
        at = {n: 6 * i for i, n in enumerate(names)}
        pos = {b.name: np.array([self.x_shift + b.x, 0.0, b.z]) for b in self.body_list}
        geo = [bumpstop_row(at[a], at[b], pA, pB, (pos[b] + pB) - (pos[a] + pA), *stops)
               for a, b, pA, pB, _, stops in self._bump_rows]
        self.bump_geo = np.ascontiguousarray(geo, float).reshape(-1, BUMP_ROW)
        nB = self.bump_geo.shape[0]
        self.bump_base = np.array([row[4] for row in self._bump_rows]).reshape(-1, 3)
        self.bump_offset = self.bump_base.copy()
        self.bump_nodes = [self.body_node[n] for n in names]
        self._bump_disp = np.zeros((nB, 3))
        n_b = 6 * len(names)
        bumpstop_forces(np.zeros(n_b), self.bump_geo, self.bump_offset, np.zeros(n_b),
                        self._bump_disp)                          # compile / load cache
        bumpstop_jacobian(np.zeros(n_b), self.bump_geo, self.bump_offset, 1.0, 0,
                          np.zeros((144 * nB, 3)))

    def _suspensions(self):
        veh = self.veh
        cars = {c.name: c for c in veh.cars}
        self._lin = lin = LinearSuspension(
            {b.name: [self.x_shift + b.x, 0.0, b.z] for b in self.body_list})
        self._bump_rows = []              # (body A, body B, pA, pB, offset, gaps and rates)
        for bg in veh.bogies:
            p = bg.params
            fr = f"bogie_{bg.number}"
            zf = float(p["height_m"])
            a = float(p["half_wheelbase_m"])
            pri, sec = p["primary"], p["secondary"]
            kp, cp, bp = pri["k_xyz"], pri["c_xyz"], float(pri["half_track_m"])
            Fbox = (veh.secondary_load[bg.number - 1] + float(p["mass_kg"]) * G) / 4.0
            for n, xa in zip(bg.wheelsets, (a, -a)):
                for sg in (1.0, -1.0):
                    self._csd(f"wheelset_{n}", fr, [0.0, sg * bp, 0.0], [xa, sg * bp, veh.r0 - zf],
                              kp, cp, [0.0, 0.0, Fbox / float(kp[2])], kin=kp)
            car = cars[bg.car]
            xr = bg.x - car.x
            zs = float(sec["height_m"])
            ks, cs, bs = sec["k_xyz"], list(sec["c_xyz"]), float(sec["half_track_m"])
            cs[1] += 0.5 * float(p["lateral_damper"]["c"])     # lateral damper split on both sides
            bump = p["bumpstops"]
            stops = (float(bump["lateral_gap_m"]), float(bump["lateral_k"]),
                     float(bump["vertical_gap_m"]), float(bump["vertical_k"]))
            Fs = 0.5 * veh.secondary_load[bg.number - 1]
            # Vertical air-spring force on an axial spring between points L/2 below and above the
            # seat: the force pair stays collinear, so the roll moment of a laterally displaced
            # car body reaches the bogie (a Cartesian spring would drop the couple F_z * dy). The
            # resulting negative lateral stiffness F_s/L is added back to the lateral spring.
            Lax = float(sec.get("vertical_axis_length_m", 8.0))
            kz, cz = float(ks[2]), float(cs[2])
            kc = [float(ks[0]), float(ks[1]) + Fs / Lax, 0.0]
            cc = [float(cs[0]), float(cs[1]), 0.0]
            for sg in (1.0, -1.0):
                self._csd(fr, car.name, [0.0, sg * bs, zs - zf], [xr, sg * bs, zs - car.z], kc,
                          cc, [0.0, 0.0, 0.0], stops, settle=True, kin=[kc[0], kc[1], kz])
                lin.axial(fr, car.name, [0.0, sg * bs, zs - zf - 0.5 * Lax],
                          [xr, sg * bs, zs - car.z + 0.5 * Lax], kz, cz, Lax + Fs / kz, settle=True)
                by = float(p["yaw_damper"]["half_track_m"])
                self._csd(fr, car.name, [0.0, sg * by, zs - zf], [xr, sg * by, zs - car.z],
                          [0.0, 0.0, 0.0], [float(p["yaw_damper"]["c"]), 0.0, 0.0], settle=True)
            self._csd(fr, car.name, [0.0, 0.0, zs - zf], [xr, 0.0, zs - car.z],
                      [float(p["traction_rod"]["k"]), 0.0, 0.0], [0.0, 0.0, 0.0])
            k_roll = float(p["anti_roll_bar"]["k_roll"])
            if k_roll > 0.0:          # anti-roll bar: roll stiffness between frame and car body
                lin.roll(fr, car.name, k_roll)
        for art in veh.articulations:
            host, car = cars[art["host"]], cars[art["car"]]
            self._csd(host.name, car.name, [art["x"] - host.x, 0.0, art["z"] - host.z],
                      [art["x"] - car.x, 0.0, art["z"] - car.z], [art["k"]] * 3, [art["c"]] * 3,
                      [0.0, 0.0, veh.articulation_load[car.name] / art["k"]], kin=[art["k"]] * 3)
        for cp in veh.couplers:
            c0, c1 = cars[cp["cars"][0]], cars[cp["cars"][1]]
            lin.axial(c0.name, c1.name, [cp["dx"][0], 0.0, cp["z"] - c0.z],
                      [cp["dx"][1], 0.0, cp["z"] - c1.z], cp["k"], cp["c"])
        self._linear_object(lin)
        if self._bump_rows:
            self._bumpstop_setup()

    def _linear_object(self, lin: LinearSuspension):
        """All linear suspension elements in one ObjectGenericODE2 on the bodies they join, with
        constant stiffness and damping matrices. Its Jacobian user function adds nothing: Exudyn
        then adds f_q K + f_qt D itself, where without one it differentiates the object
        numerically (2 n_q evaluations of the object; its share: docs/validation.md, "Train
        model")."""
        names = list(dict.fromkeys(n for pair in lin.pairs for n in pair))
        if not names:
            return
        at = {n: 6 * i for i, n in enumerate(names)}
        n_q = 6 * len(names)
        K, D, Ds = (np.zeros((n_q, n_q)) for _ in range(3))
        f = np.zeros(n_q)
        for (a, b), (Kp, Dp, Dsp, fp) in lin.pairs.items():
            idx = np.r_[at[a]:at[a] + 6, at[b]:at[b] + 6]
            ix = np.ix_(idx, idx)
            K[ix] += Kp
            D[ix] += Dp
            Ds[ix] += Dsp
            f[idx] += fp
        nodes = [self.body_node[n] for n in names]
        obj = self.mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=nodes, stiffnessMatrix=sparse_matrix(K), dampingMatrix=sparse_matrix(D),
            forceVector=f.tolist(), jacobianUserFunction=_no_jacobian(n_q)))
        self._lin_objects.append((obj, D, Ds))

    def _contact(self):
        veh, mbs = self.veh, self.mbs
        names = [f"wheelset_{n}" for n in self.ws_numbers]
        self.ws_nodes = [self.body_node[n] for n in names]
        self.refx = np.array([mbs.GetNodeParameter(n, "referenceCoordinates")[0]
                              for n in self.ws_nodes])
        self.refz = np.array([mbs.GetNodeParameter(n, "referenceCoordinates")[2]
                              for n in self.ws_nodes])
        nW = len(names)
        ctc, trk = veh.contact, veh.track
        table = veh.zone_table
        self.tab = np.ascontiguousarray(table.data.copy())
        self.tab[:, 5:9] *= float(ctc["creep_factor"])       # Kalker coefficients k11..k33
        Q = veh.wheel_load[np.array(self.ws_numbers) - 1]
        pen = [_contact.static_penetration(table, q) for q in Q]
        H0 = pen[0][0]
        self.dv0 = np.array([d for _, d in pen])
        self.flexible = trk["model"] == "flexible" and self.track_allowed
        self.prm = _contact.param_vector(
            self.V, veh.r0, veh.b, float(ctc["mu"]), float(ctc["alpha_hc"]), float(ctc["k_pitch"]),
            float(ctc["c_pitch"]), veh.wheelset["inertia"][1], bool(ctc["gyro"]), self.flexible,
            float(trk["rail_half_distance_m"]), table, H0, self.rails.s0, self.rails.step,
            spin=ctc["spin"], lead=bool(ctc.get("contact_point_lead", False)))
        nodes = list(self.ws_nodes)
        n_q = 6 * nW
        if self.flexible:
            n_t = 3 * nW
            self.track_node = mbs.AddNode(NodeGenericODE2(
                referenceCoordinates=[0.0] * n_t, initialCoordinates=[0.0] * n_t,
                initialCoordinates_t=[0.0] * n_t, numberOfODE2Coordinates=n_t))
            br = float(trk["rail_half_distance_m"])
            lat, ver, rol = trk["lateral"], trk["vertical"], trk["roll"]
            # vertical: one spring-damper under each rail (k/2, c/2 at +-b_rail) gives the roll
            # stiffness k b_rail^2 and damping c b_rail^2
            m = np.tile([lat["mass_kg"], ver["mass_kg"], rol["inertia_kgm2"]], nW)
            k = np.tile([lat["k"], ver["k"], ver["k"] * br * br], nW)
            c = np.tile([lat["c"], ver["c"], ver["c"] * br * br], nW)
            # static preload: the track carries the wheelset loads at zero deflection
            f0 = np.zeros(n_t)
            f0[1::3] = 2.0 * Q
            mbs.AddObject(ObjectGenericODE2(nodeNumbers=[self.track_node], massMatrix=_diag(m),
                                            stiffnessMatrix=_diag(k), dampingMatrix=_diag(c),
                                            forceVector=f0.tolist()))
            nodes.append(self.track_node)
            n_q += n_t
        #: the spin as a degree of freedom: one coordinate per wheelset, its velocity the spin
        #: minus V / r0, the spin inertia I_y of the wheelset as its mass (no stiffness)
        self.spin_dof = int(self.prm[_contact.P_SPIN]) == _contact.SPIN_DOF
        if self.spin_dof:
            self.spin_node = mbs.AddNode(NodeGenericODE2(
                referenceCoordinates=[0.0] * nW, initialCoordinates=[0.0] * nW,
                initialCoordinates_t=[0.0] * nW, numberOfODE2Coordinates=nW))
            mbs.AddObject(ObjectGenericODE2(nodeNumbers=[self.spin_node],
                                            massMatrix=_diag([veh.wheelset["inertia"][1]] * nW)))
            nodes.append(self.spin_node)
            n_q += nW
        self.n_contact_q = n_q
        # the bumpstops' bodies follow in the same object: one Python call per right-hand side
        # and per Jacobian for both (each call's conversions cost: docs/validation.md,
        # "Performance")
        bump = bool(getattr(self, "_bump_rows", []))
        if bump:
            nodes += self.bump_nodes
        n_c, n_all = n_q, n_q + (6 * len(self.bump_nodes) if bump else 0)
        self.kappa = np.zeros(nW)
        self.ext = np.zeros((nW, 6))
        self.gen = np.zeros(n_all)
        self.wheel = np.zeros((nW, 2, 3))
        nZ = self.tab.shape[0]
        self.normal = np.zeros((nW, 2, nZ))
        self._g2 = np.zeros(n_q)
        self._w2 = np.zeros((nW, 2, 3))
        self._n2 = np.zeros((nW, 2, nZ))
        kern = _contact.contact_forces
        # the kernel evaluates the rail splines itself: RailTable.C is updated in place
        args = (self.refx, self.refz, self.rails.C, self.prm, self.dv0, self.tab, self.kappa,
                self.ext, self.gen, self.wheel, self.normal)
        self._args = args

        counter = self.n_rhs = np.zeros(2, dtype=np.int64)   # force and Jacobian evaluations
        nb = 6 + (3 if self.flexible else 0) + (1 if self.spin_dof else 0)
        n_jc = nW * nb * nb
        jac_out = np.zeros((n_jc + (144 * self.bump_geo.shape[0] if bump else 0), 3))
        jac_b = jac_out[n_jc:]
        jac = _contact.contact_jacobian
        gen = self.gen
        if bump:
            geo, off, disp = self.bump_geo, self.bump_offset, self._bump_disp
            both, both_args = contact_and_bumpstop_forces, (*args, geo, off, disp, n_c)

            def force_uf(mbs, t, itemNumber, q, q_t):
                # Exudyn passes lists; np.fromiter converts them in half the time of np.asarray,
                # and a list goes back faster than an array
                counter[0] += 1
                both(np.fromiter(q, float, n_all), np.fromiter(q_t, float, n_c), *both_args)
                return gen.tolist()
        else:
            def force_uf(mbs, t, itemNumber, q, q_t):
                counter[0] += 1
                kern(np.fromiter(q, float, n_all), np.fromiter(q_t, float, n_c), *args)
                return gen.tolist()

        def jacobian_uf(mbs, t, itemNumber, q, q_t, f_q, f_qt):
            # block-diagonal per wheelset (see contact_jacobian); Exudyn's own numerical
            # Jacobian of the object would evaluate all contacts 2 n_q times
            counter[1] += 1
            qa = np.fromiter(q, float, n_all)
            jac(qa, np.fromiter(q_t, float, n_c), *args, float(f_q), float(f_qt), jac_out)
            n = n_jc
            if bump:
                n += bumpstop_jacobian(qa[n_c:], geo, off, float(f_q), n_c, jac_b)
            mc = exu.MatrixContainer()
            mc.SetWithSparseMatrixCSR(n_all, n_all, jac_out[:n], useDenseMatrix=False)
            return mc

        self._kern = kern
        force_uf(None, 0.0, 0, np.zeros(n_all), np.zeros(n_all))       # compile / load cache
        jacobian_uf(None, 0.0, 0, np.zeros(n_all), np.zeros(n_all), 1.0, 1.0)
        counter[:] = 0
        #: the object of the train's nonlinear forces: the wheel-rail contacts (its force user
        #: function calls the contact kernel) and the secondary bumpstops
        self.contact_object = mbs.AddObject(ObjectGenericODE2(
            nodeNumbers=nodes, forceUserFunction=force_uf, jacobianUserFunction=jacobian_uf))
        #: zones whose contact angle exceeds 45 deg somewhere: flange zones (contact events)
        self.flange_zones = np.flatnonzero(np.degrees(self.tab[:, 1, :]).max(axis=1) > 45.0)
        if self.spin_dof:
            self._rolling_spin()

    def _rolling_spin(self):
        """Start each wheelset's spin where its axle torque vanishes at the initial state (the
        rolling radius of the centred wheel on the profiles is not exactly r0): the run then
        starts at rest, without a spin-up transient. Secant iterations on all wheelsets at once
        (each one's torque depends on its own spin only)."""
        mbs, nW = self.mbs, len(self.ws_nodes)
        parts = [self.ws_nodes] + ([[self.track_node]] if self.flexible else [])
        q = np.concatenate([np.ravel([mbs.GetNodeParameter(n, "initialCoordinates") for n in p])
                            for p in parts] + [np.zeros(nW)])
        qt = np.concatenate([np.ravel([mbs.GetNodeParameter(n, "initialCoordinates_t") for n in p])
                             for p in parts] + [np.zeros(nW)])
        ks = slice(q.size - nW, q.size)
        gen = np.zeros(q.size)
        args = list(self._args)
        args[8] = gen

        def torque(w):
            qt[ks] = w
            _contact.contact_forces(q, qt, *args)
            return gen[ks].copy()

        w0, w1 = np.zeros(nW), np.full(nW, 1e-3 * self.V / self.veh.r0)
        t0, t1 = torque(w0), torque(w1)
        for _ in range(20):
            dt = t1 - t0
            step = np.where(dt != 0.0, -t1 * (w1 - w0) / np.where(dt != 0.0, dt, 1.0), 0.0)
            w0, t0 = w1, t1
            w1 = w1 + step
            t1 = torque(w1)
            if np.all(np.abs(step) < 1e-12 * self.V / self.veh.r0):
                break
        mbs.SetNodeParameter(self.spin_node, "initialCoordinates_t", w1.tolist())

    def _curve_loads(self):
        self.curved = self.design.curvature_class != "tangent"
        self.curve_load_idx = []
        if not self.curved:
            return
        others = [b for b in self.body_list if b.kind != "wheelset"]
        self.curve_bodies = others
        self.curve_refx = np.array([self.x_shift + b.x for b in others])
        self.curve_mass = np.array([b.mass for b in others])
        self.ws_mass = self.veh.wheelset["mass"]
        self.curve_load_idx = [self.body_row[b.name] for b in others]
        self._kinematic_offsets()

    def _kinematic_offsets(self):
        """Suspension loads of the curve geometry that the unrolled frame does not show.

        Bodies are straight: a point at distance d ahead of a body's centre lies kappa d^2 / 2
        outside the track centre line there, and two bodies whose centres are Delta s apart
        differ in heading by kappa Delta s. For an element joining marker pA on body A and pB
        on body B (coincident in the reference state) this adds the relative displacement
        dy = -kappa (dB^2 - dA^2) / 2 and, through the relative yaw kappa (dA - dB), the
        longitudinal dx = -pB_y kappa (dA - dB); the element's stiffness turns them into a
        force pair (mandatory yaw of the wheelsets in the bogie, offsets of bogies under the
        car body). Likewise the track twist of a cant transition rolls the two bodies' track
        frames apart by phi' (dA - dB), giving dz = pB_y phi' (dA - dB). Linear in kappa and
        phi': G, Gt (6 n_bodies, n_elements) per unit curvature and per unit cant rate."""
        names = [b.name for b in self.body_list]
        pos = {b.name: self.x_shift + b.x for b in self.body_list}
        G = np.zeros((6 * len(names), len(self._kin)))
        Gt = np.zeros_like(G)
        s_el = np.zeros(len(self._kin))
        for e, (a, b, pA, pB, kx, ky, kz) in enumerate(self._kin):
            dA, dB = pA[0], pB[0]
            ia, ib = 6 * names.index(a), 6 * names.index(b)
            fB = -np.array([kx * (-pB[1] * (dA - dB)), ky * (-(dB * dB - dA * dA) / 2.0), 0.0])
            tB = -np.array([0.0, 0.0, kz * pB[1] * (dA - dB)])
            for M, f in ((G, fB), (Gt, tB)):
                M[ib:ib + 3, e] += f
                M[ib + 3:ib + 6, e] += np.cross(pB, f)
                M[ia:ia + 3, e] -= f
                M[ia + 3:ia + 6, e] -= np.cross(pA, f)
            s_el[e] = pos[a] + dA
        self._kin_G, self._kin_Gt, self._kin_s = G, Gt, s_el
        # elements whose own offset follows the curve: offset = -(relative displacement the
        # curve adds), per unit curvature, at the element's track position
        self._offset_unit = np.array([[pB[1] * (pA[0] - pB[0]), (pB[0] ** 2 - pA[0] ** 2) / 2.0]
                                      for _, _, _, pA, pB, _ in self._offset_elements]
                                     ).reshape(-1, 2)
        self._offset_s = np.array([pos[a] + pA[0] for _, a, _, pA, _, _ in self._offset_elements])
        self._ws_rows = np.array([names.index(f"wheelset_{n}") for n in self.ws_numbers], dtype=int)
        self._other_rows = np.array([names.index(b.name) for b in self.curve_bodies], dtype=int)
