"""The train's suspensions as linear elements: constant stiffness and damping matrices.

Every suspension element of the consist (primary and secondary springs and dampers, yaw and
lateral dampers, traction rods, anti-roll bars, articulations, couplers) joins two rigid bodies at
two attachment points. With the small body rotations of a train on track (milliradians), the
relative displacement of the two points is linear in the bodies' coordinates
[u_x, u_y, u_z, theta_x, theta_y, theta_z] (the model's small rotations, R ~ I + [theta]x):

    d = d0 + L q_e,   L = [-I, [p_A]x, I, -[p_B]x]   (q_e = [u_A, theta_A, u_B, theta_B])

and an element's force on body A is f = K3 (d - offset) + C3 d' (minus that on B), its generalized
forces -L^T f. Summed over the elements of each pair of bodies this is K q + D q' = f_static:
one Exudyn ObjectGenericODE2 per pair with constant sparse matrices, evaluated and
differentiated in C++ without a per-element marker evaluation (the connectors they replace were
~45 % of every right-hand side and ~60 % of every Jacobian of the articulated train).

Kept from the exact connectors, to first order: the lever arms rotating with the bodies under the
static preloads (geometric stiffness [f0]x[p]x on the rotation coordinates), and for an axial
spring its direction following the displacement (transverse stiffness T0 / l of a preloaded
spring: the air-spring column's couple). Dropped: second-order terms in the rotations
(theta^2 p, micrometres on a train). Linear suspensions with nonlinear wheel-rail contact are
the usual small-displacement formulation of railway vehicle dynamics codes (recalled, not
checked against a source here).
The secondary bumpstops (dead-zone springs): :func:`bumpstop_forces` (numba) with the same
kinematics, called by the train model's nonlinear force object beside the wheel-rail contacts.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def _skew(p) -> np.ndarray:
    x, y, z = (float(v) for v in p)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def relative_displacement_map(pA, pB) -> np.ndarray:
    """L (3, 12): relative displacement of point pB on body B from point pA on body A per unit
    [u_A, theta_A, u_B, theta_B] (small rotations: theta x p = -[p]x theta)."""
    return np.hstack([-np.eye(3), _skew(pA), np.eye(3), -_skew(pB)])


class LinearSuspension:
    """Accumulates the suspension elements between pairs of bodies: K, D, D_settle (12, 12) and
    f_static (12,) per pair, on the coordinates [u_A, theta_A, u_B, theta_B].

    ``positions``: {body name: reference position (3,) of its centre}. One Exudyn object per pair
    keeps each object's matrices small (Exudyn adds an object's Jacobian entry by entry)."""

    def __init__(self, positions: dict):
        self.pos = {n: np.asarray(p, float) for n, p in positions.items()}
        #: (body A, body B) -> [K, D, D_settle, f]
        self.pairs: dict[tuple[str, str], list] = {}

    def _pair(self, a, b) -> list:
        if (a, b) not in self.pairs:
            self.pairs[(a, b)] = [np.zeros((12, 12)), np.zeros((12, 12)), np.zeros((12, 12)),
                                  np.zeros(12)]
        return self.pairs[(a, b)]

    def _add(self, a, b, pA, pB, K3, C3, f0, settle):
        pA, pB = np.asarray(pA, float), np.asarray(pB, float)
        L = relative_displacement_map(pA, pB)
        K, D, Ds, f = self._pair(a, b)
        K += L.T @ K3 @ L
        De = L.T @ C3 @ L
        D += De
        if settle:
            Ds += De
        f -= L.T @ f0
        # the static force f0 on lever arms that rotate with the bodies: moment (R p) x F
        F0 = _skew(f0)
        K[3:6, 3:6] -= F0 @ _skew(pA)     # F_A = +f0
        K[9:12, 9:12] += F0 @ _skew(pB)   # F_B = -f0

    def _d0(self, a, b, pA, pB) -> np.ndarray:
        return (self.pos[b] + np.asarray(pB, float)) - (self.pos[a] + np.asarray(pA, float))

    def cartesian(self, a, b, pA, pB, k, c, offset=(0.0, 0.0, 0.0), settle=False) -> None:
        """Springs and dampers along the global axes (Exudyn's CartesianSpringDamper):
        f = k (d - offset) + c d'."""
        k, c = np.asarray(k, float), np.asarray(c, float)
        f0 = k * (self._d0(a, b, pA, pB) - np.asarray(offset, float))
        self._add(a, b, pA, pB, np.diag(k), np.diag(c), f0, settle)

    def axial(self, a, b, pA, pB, k, c, reference_length=None, settle=False) -> None:
        """A spring-damper along the line of its two points (Exudyn's SpringDamper): tension
        k (l - l0) + c l'; ``reference_length`` None: the reference distance (no preload)."""
        d0 = self._d0(a, b, pA, pB)
        length = float(np.linalg.norm(d0))
        n = d0 / length
        l0 = length if reference_length is None else float(reference_length)
        T0 = float(k) * (length - l0)
        P = np.outer(n, n)
        K3 = float(k) * P + (T0 / length) * (np.eye(3) - P)
        self._add(a, b, pA, pB, K3, float(c) * P, T0 * n, settle)

    def roll(self, a, b, k_roll) -> None:
        """A torsion spring on the relative roll of two bodies (an anti-roll bar)."""
        K = self._pair(a, b)[0]
        k = float(k_roll)
        K[3, 3] += k
        K[9, 9] += k
        K[3, 9] -= k
        K[9, 3] -= k


# ----------------------------------------------------------------------------- bumpstops
#: a bumpstop row of the table given to :func:`bumpstop_forces`: the offsets of bodies A and B in
#: the object's coordinates, the map L (3 x 12, row-major) of :func:`relative_displacement_map`,
#: the reference relative position d0 (3), then gap_y, k_y, gap_z, k_z
BUMP_ROW = 2 + 36 + 3 + 4


def bumpstop_row(iA: int, iB: int, pA, pB, d0, gap_y, k_y, gap_z, k_z) -> np.ndarray:
    return np.concatenate([[iA, iB], relative_displacement_map(pA, pB).ravel(), d0,
                           [gap_y, k_y, gap_z, k_z]]).astype(float)


@njit(cache=True)
def _bump_disp(j, q, geo, offset, d):
    """Displacement of bumpstop j's two points relative to the curve (minus its offset)."""
    iA, iB = int(geo[j, 0]), int(geo[j, 1])
    for r in range(3):
        v = geo[j, 38 + r] - offset[j, r]
        for c in range(6):
            v += geo[j, 2 + 12 * r + c] * q[iA + c] + geo[j, 2 + 12 * r + 6 + c] * q[iB + c]
        d[r] = v


@njit(cache=True)
def bumpstop_forces(q, geo, offset, gen, disp):
    """Generalized forces ``gen`` (len(q),) of the secondary bumpstops (lateral two-sided,
    vertical one-sided in compression, dead zones ``gap``) and their displacements ``disp``
    (n, 3) relative to the curve (the small-angle kinematics of the linear suspension)."""
    gen[:] = 0.0
    d = np.empty(3)
    for j in range(geo.shape[0]):
        _bump_disp(j, q, geo, offset, d)
        disp[j, :] = d
        fy = geo[j, 42] * (max(d[1] - geo[j, 41], 0.0) + min(d[1] + geo[j, 41], 0.0))
        fz = -geo[j, 44] * max(-d[2] - geo[j, 43], 0.0)
        if fy == 0.0 and fz == 0.0:
            continue
        iA, iB = int(geo[j, 0]), int(geo[j, 1])
        for c in range(6):       # Q = -L^T f, f = (0, fy, fz) on A, -f on B
            gen[iA + c] -= geo[j, 2 + 12 + c] * fy + geo[j, 2 + 24 + c] * fz
            gen[iB + c] -= geo[j, 2 + 12 + 6 + c] * fy + geo[j, 2 + 24 + 6 + c] * fz
    return gen


@njit(cache=True)
def bumpstop_jacobian(q, geo, offset, f_q, shift, out):
    """Jacobian of the left-hand side, f_q L^T (df/dd) L, of the engaged bumpstops as triplets
    (row + shift, column + shift, value) in ``out`` (n * 144, 3); returns the number written
    (a bumpstop in its dead zone contributes nothing)."""
    d = np.empty(3)
    idx = np.empty(12, dtype=np.int64)
    r = 0
    for j in range(geo.shape[0]):
        _bump_disp(j, q, geo, offset, d)
        ky = geo[j, 42] if abs(d[1]) > geo[j, 41] else 0.0
        kz = geo[j, 44] if -d[2] > geo[j, 43] else 0.0
        if ky == 0.0 and kz == 0.0:
            continue
        iA, iB = int(geo[j, 0]), int(geo[j, 1])
        for c in range(6):
            idx[c] = iA + c + shift
            idx[6 + c] = iB + c + shift
        for a in range(12):
            for b in range(12):
                out[r, 0] = idx[a]
                out[r, 1] = idx[b]
                out[r, 2] = f_q * (geo[j, 14 + a] * ky * geo[j, 14 + b]
                                   + geo[j, 26 + a] * kz * geo[j, 26 + b])
                r += 1
    return r
