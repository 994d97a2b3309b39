"""The authors' point-contact grasp: their Simulink plant as equations, on Python floats.

Each hand touches one side of the object and is constrained only along the object's normal
``n = (cos th, sin th)``; ``t = (sin th, -cos th)`` is the tangent. The joint angles ``q`` are states of
their own, integrated from ``qdot = A zdot`` (the authors' integrator ``q``; not recomputed from ``z``), so
the plant's state is ``x = [z, dz, q]`` (12,). Per arm i, with hand tip ``p_i = (x_i, y_i)`` and position
Jacobian ``J_i`` (2x3) at ``q_i`` (``docs``: the authors' ``parasyst3.m``, ``dyna3_ref.m``,
``Cp_system_ref.m``, ``Gp_system_ref.m``, ``velo_q1_q2.m``, ``Y1_position.m``, ``Y2_position.m``):

- ``Y_i = (x - x_i) sin th - (y - y_i) cos th`` (``point_contact_Y2 = "printed"``: ``sin th`` for ``cos th``
  in ``Y_2``, as their ``Y2_position.m``)
- ``JB_i = n^T J_i`` (1x3), ``B_i = JB_i^T / |JB_i|^2``, ``a_i = [cos th, sin th, -Y_i]``, ``A_i = B_i a_i``
  (3x3, rank 1), ``A = [A_1; A_2]`` (6x3): ``qdot = A zdot``
- ``Adot_i = B_i (adot_i - JBdot_i A_i)`` with ``JBdot_i = [-sin th, cos th] omega J_i + n^T Jdot_i`` and
  ``adot_i = [-sin th omega, cos th omega, -Ydot_i]``; ``Ydot_1 = [sin th, -cos th, L/2] zdot -
  [sin th, -cos th] J_1 qdot_1``, ``Ydot_2`` the same with ``-L/2``. Their plant drops ``Ydot_i``
  (``Cp_system_ref.m``: ``dY1 = 0; dY2 = 0``), their controller keeps it: ``keep_dY``.
- ``BT`` (6x4): columns ``J_1^T n``, ``J_1^T t`` (arm 1's rows), ``-J_2^T n``, ``J_2^T t`` (arm 2's rows)
- ``E`` (3x4) ``= [[c, s, -c, s], [s, -c, -s, -c], [-Y_1, L/2, Y_2, sigma L/2]]`` with ``sigma = -1``
  ("corrected", ``F_force.m``) or ``+1`` ("printed", ``dyna3.m``, ``Gp_system*.m``); ``E^+ = E^T (E E^T)^-1``
- ``M_0 = diag(m_o, m_o, I_o)``, ``G_0 = (0, m_o g, 0)``; ``H``, ``C``, ``G`` the arms' (``arm.py``)
- ``Hp = H A + BT E^+ M_0``, ``Cp = C A + H Adot``, ``Gp = G + BT E^+ G_0``
- plant: ``zddot = lstsq(Hp, tau - tau_d - Cp zdot - Gp)`` (the 6x3 least squares of MATLAB's backslash,
  here by Householder QR), ``qdot = A zdot``

``L`` is the object's width (``object_size[0]``). The contact forces ``f_c = E^+ (M_0 zddot + G_0)``
(``F_force.m``) give the wrenches on the object, ``f_n1 n + f_t1 t`` at hand 1 and ``-f_n2 n + f_t2 t`` at
hand 2, no moment (a point contact). For the controllers (their nominal model) the same terms give
``joint_rates`` (``A y``), ``reference_torques`` (``H (A zddot_r + Adot zdot_r) + C A zdot_r + G``, with
``Ydot_i`` kept, as their controller has it) and ``contact_torques`` (``BT E^+ F_z``): ``Hp zddot_r + Cp zdot_r
+ Gp`` is ``reference_torques + contact_torques(M_0 zddot_r + G_0)``.

Everything is written out on Python floats in the order ``dualarm_fmu/native/point_contact.c`` computes it
(the two agree to round-off, ``tests/test_point_contact.py``); :meth:`PointContactChain.matrices` builds
the documented arrays for readers and tests.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .arm import (PlanarArms, coriolis_matrix, dynamics_phi_arm, gravity_torques, jacobian_inverse_phi_arm,
                  jacobian_matrix, mass_matrix)
from .closed_chain import ClosedChain, _solve_spd3, condition_product
from .errors import SingularPoseError
from .params import PlantParams
from .rigid_object import RigidObject

#: Relative size of a diagonal entry of Hp's QR factor below which Hp counts as rank deficient
#: (6 x machine epsilon, MATLAB's rank tolerance for a 6x3 matrix); E E^T counts as singular where its
#: condition number reaches the inverse.
RANK_TOLERANCE = 6.0 * 2.220446049250313e-16


class ContactArm(NamedTuple):
    """Torque-independent terms of one arm at a point-contact state (Python floats)."""

    c1: float        # cos, sin of the absolute link angles phi_1..3
    s1: float
    c2: float
    s2: float
    c3: float
    s3: float
    sin_q2: float
    J: tuple         # position Jacobian J_i (2x3), row by row, m/rad
    Y: float         # tangential offset Y_i, m
    JB: tuple        # JB_i = n^T J_i = J_i^T n (3), m
    B: tuple         # B_i = JB_i^T / |JB_i|^2 (3), rad/m
    v: float         # a_i zdot, the normal velocity, m/s (qdot_i = B_i v)
    dq: tuple        # qdot_i = A_i zdot (3), rad/s
    beta: float      # JBdot_i B_i, 1/s
    dY: float        # Ydot_i as the controller has it, m/s
    JT: tuple        # J_i^T t (3), m
    H: tuple         # mass matrix (9), kg m^2
    C: tuple         # Coriolis matrix at qdot_i (9), kg m^2/s
    G: tuple         # gravity torques (3), N m
    HB: tuple        # H_i B_i (3)


class ContactState(NamedTuple):
    """Result of one point-contact evaluation (Python floats)."""

    z: tuple         # (x, y, theta)
    dz: tuple
    q: tuple         # (6,) joint angles
    arms: tuple      # (ContactArm, ContactArm)
    E: tuple         # grasp matrix (3x4), row by row
    Ep: tuple        # E^+ (4x3), row by row
    P: tuple         # BT E^+ (6x3), row by row
    Hp: tuple        # (6x3), row by row
    b: tuple         # Cp zdot + Gp (6) with Ydot_i dropped (the plant's), N m


def least_squares(Hp: tuple, r: list[float]) -> tuple[float, float, float]:
    """``argmin |Hp x - r|`` for Hp (6x3, row by row) and r (6) by Householder QR (MATLAB's ``Hp \\ r``).

    Raises SingularPoseError if Hp is rank deficient (a diagonal entry of R below RANK_TOLERANCE times
    the first).
    """
    a = [list(Hp[3 * i:3 * i + 3]) for i in range(6)]
    r = list(r)
    diag = [0.0, 0.0, 0.0]
    for k in range(3):
        norm2 = 0.0
        for i in range(k, 6):
            norm2 += a[i][k] * a[i][k]
        norm = math.sqrt(norm2)
        alpha = -norm if a[k][k] >= 0.0 else norm
        diag[k] = alpha
        if alpha == 0.0 or not abs(alpha) > RANK_TOLERANCE * abs(diag[0]):
            raise SingularPoseError(f"point-contact Hp rank deficient (|R[{k},{k}]| = {abs(alpha)!r})")
        # v = a[k:, k] - alpha e_1, v^T v = 2 (norm2 - alpha a_kk)
        a[k][k] -= alpha
        vv = norm2 - alpha * a[k][k] - alpha * alpha
        vv = vv + vv
        for j in range(k + 1, 3):
            dot = 0.0
            for i in range(k, 6):
                dot += a[i][k] * a[i][j]
            f = (dot + dot) / vv
            for i in range(k, 6):
                a[i][j] -= f * a[i][k]
        dot = 0.0
        for i in range(k, 6):
            dot += a[i][k] * r[i]
        f = (dot + dot) / vv
        for i in range(k, 6):
            r[i] -= f * a[i][k]
    x2 = r[2] / diag[2]
    x1 = (r[1] - a[1][2] * x2) / diag[1]
    x0 = (r[0] - a[0][1] * x1 - a[0][2] * x2) / diag[0]
    return x0, x1, x2


def _norm_inf(M: list[float]) -> float:
    """Largest absolute row sum of a 3x3 M given as 9 floats row by row."""
    worst = 0.0
    for i in range(3):
        row = abs(M[3 * i]) + abs(M[3 * i + 1]) + abs(M[3 * i + 2])
        if row > worst:
            worst = row
    return worst


def _mat3_vec(M: tuple, v0: float, v1: float, v2: float) -> tuple[float, float, float]:
    """``M v`` for a 3x3 M given as 9 floats row by row."""
    return (M[0] * v0 + M[1] * v1 + M[2] * v2, M[3] * v0 + M[4] * v1 + M[5] * v2,
            M[6] * v0 + M[7] * v1 + M[8] * v2)


class PointContactChain:
    """The authors' point-contact model of two arms and an object, with the closed chain's products.

    Parameters
    ----------
    params : PlantParams
        Arms, object mass and inertia, ``object_size[0]`` (L), gravity, ``point_contact_E`` and
        ``point_contact_Y2``. ``grasp_points`` and ``hand_angles`` only place the hands at t = 0
        (:meth:`initial_joint_angles`).
    """

    #: The model's state is ``[z, dz, q]``.
    STATE_SIZE = 12

    def __init__(self, params: PlantParams) -> None:
        self.params = params
        self.arms = PlanarArms(params)
        self.body = RigidObject(params)
        self.half_length = 0.5 * float(params.object_size[0])
        self.sigma = 1.0 if params.point_contact_E == "printed" else -1.0
        self.y2_printed = params.point_contact_Y2 == "printed"

    # ------------------------------------------------------------------ evaluation on floats
    def evaluate(self, z: tuple, dz: tuple, q: tuple) -> ContactState:
        """All torque-independent terms at pose z (3 floats), velocity dz (3) and joint angles q (6).

        Raises
        ------
        SingularPoseError
            If an arm's Jacobian has no component along the normal (``JB_i = 0``), E E^T is not positive
            definite or its condition number (infinity norm) reaches 1 / RANK_TOLERANCE, or Hp is rank
            deficient.
        """
        x, y, theta = z
        dx, dy, omega = dz
        c, s = math.cos(theta), math.sin(theta)
        L2 = self.half_length
        arms = []
        for a, k in enumerate(self.arms.constants):
            q1, q2, q3 = q[3 * a], q[3 * a + 1], q[3 * a + 2]
            phi2 = q1 + q2
            phi3 = phi2 + q3
            c1, s1, c2, s2, c3, s3 = math.cos(q1), math.sin(q1), math.cos(phi2), math.sin(phi2), math.cos(phi3), \
                math.sin(phi3)
            cos_q2, sin_q2 = math.cos(q2), math.sin(q2)
            x_t = k.base_x + k.l1 * c1 + k.l2 * c2 + k.l3 * c3
            y_t = k.base_y + k.l1 * s1 + k.l2 * s2 + k.l3 * s3
            J = jacobian_matrix(k, c1, s1, c2, s2, c3, s3)[:6]
            Y = (x - x_t) * s - (y - y_t) * (s if (a == 1 and self.y2_printed) else c)
            jb0, jb1, jb2 = c * J[0] + s * J[3], c * J[1] + s * J[4], c * J[2] + s * J[5]
            nb = jb0 * jb0 + jb1 * jb1 + jb2 * jb2
            if not nb > 0.0:
                raise SingularPoseError(f"arm {a + 1}'s Jacobian has no component along the contact normal "
                                        f"at z = {list(z)}, q = {list(q)}")
            B = (jb0 / nb, jb1 / nb, jb2 / nb)
            v = c * dx + s * dy - Y * omega
            d1, d2, d3 = B[0] * v, B[1] * v, B[2] * v
            dphi1, dphi2 = d1, d1 + d2
            dphi3 = dphi2 + d3
            w1, w2, w3 = k.l1 * dphi1, k.l2 * dphi2, k.l3 * dphi3
            # Jdot: row x = -sum_{m >= j} l_m cos(phi_m) dphi_m, row y the same with sin
            ex3 = -w3 * c3
            ex2 = ex3 - w2 * c2
            ex1 = ex2 - w1 * c1
            ey3 = -w3 * s3
            ey2 = ey3 - w2 * s2
            ey1 = ey2 - w1 * s1
            g0 = omega * (c * J[3] - s * J[0]) + (c * ex1 + s * ey1)
            g1 = omega * (c * J[4] - s * J[1]) + (c * ex2 + s * ey2)
            g2 = omega * (c * J[5] - s * J[2]) + (c * ex3 + s * ey3)
            beta = g0 * B[0] + g1 * B[1] + g2 * B[2]
            vx = J[0] * d1 + J[1] * d2 + J[2] * d3
            vy = J[3] * d1 + J[4] * d2 + J[5] * d3
            half = L2 if a == 0 else -L2
            dY = (s * dx - c * dy + half * omega) - (s * vx - c * vy)
            JT = (s * J[0] - c * J[3], s * J[1] - c * J[4], s * J[2] - c * J[5])
            dyn = dynamics_phi_arm(k, c1, s1, c2, s2, c3, s3, cos_q2, sin_q2)
            H = mass_matrix(k, dyn)
            C = coriolis_matrix(dyn, dphi1, dphi2, dphi3)
            G = gravity_torques(dyn)
            HB = _mat3_vec(H, *B)
            arms.append(ContactArm(c1, s1, c2, s2, c3, s3, sin_q2, J, Y, (jb0, jb1, jb2), B, v, (d1, d2, d3), beta,
                                   dY, JT, H, C, G, HB))
        t1, t2 = arms
        E = (c, s, -c, s,
             s, -c, -s, -c,
             -t1.Y, L2, t2.Y, self.sigma * L2)
        EEt = [0.0] * 9
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for m in range(4):
                    acc += E[4 * i + m] * E[4 * j + m]
                EEt[3 * i + j] = acc
        W = [0.0] * 9                       # (E E^T)^-1, column by column
        for j in range(3):
            col = _solve_spd3(EEt[0], EEt[1], EEt[2], EEt[4], EEt[5], EEt[8], float(j == 0), float(j == 1),
                              float(j == 2), "point-contact E E^T")
            W[j], W[3 + j], W[6 + j] = col
        condition = _norm_inf(EEt) * _norm_inf(W)
        if not condition * RANK_TOLERANCE < 1.0:       # positive definite only by round-off
            raise SingularPoseError(f"point-contact E E^T singular (condition number {condition:.3g}) "
                                    f"at z = {list(z)}, q = {list(q)}")
        Ep = [0.0] * 12                     # E^T W
        for r in range(4):
            for j in range(3):
                Ep[3 * r + j] = E[r] * W[j] + E[4 + r] * W[3 + j] + E[8 + r] * W[6 + j]
        P = [0.0] * 18                      # BT E^+
        for j in range(3):
            for col in range(3):
                P[3 * j + col] = t1.JB[j] * Ep[col] + t1.JT[j] * Ep[3 + col]
                P[9 + 3 * j + col] = -t2.JB[j] * Ep[6 + col] + t2.JT[j] * Ep[9 + col]
        M0 = (self.body.m_o, self.body.m_o, self.body.I_o)
        weight = self.body.weight
        Hp = [0.0] * 18
        b = [0.0] * 6
        da0 = omega * (c * dy - s * dx)     # adot_i zdot with Ydot_i dropped (the plant's)
        for a, t in enumerate(arms):
            av = (c, s, -t.Y)
            Cq = _mat3_vec(t.C, *t.dq)
            u = da0 - t.beta * t.v         # Adot_i zdot = B_i u
            for j in range(3):
                row = 3 * a + j
                for col in range(3):
                    Hp[3 * row + col] = t.HB[j] * av[col] + P[3 * row + col] * M0[col]
                b[row] = Cq[j] + t.HB[j] * u + t.G[j] + P[3 * row + 1] * weight
        return ContactState(tuple(z), tuple(dz), tuple(q), tuple(arms), E, tuple(Ep), tuple(P), tuple(Hp), tuple(b))

    def zddot(self, state: ContactState, tau_net: list[float]) -> tuple[float, float, float]:
        """The plant's object acceleration (3 floats): ``lstsq(Hp, tau_net - Cp zdot - Gp)``, Ydot_i dropped.

        ``tau_net``: joint torques minus disturbances (6 floats), N m. Raises SingularPoseError as evaluate.
        """
        return least_squares(state.Hp, [tau_net[i] - state.b[i] for i in range(6)])

    def joint_rates_floats(self, state: ContactState, y: tuple) -> list[float]:
        """``A y`` (6 floats) for an object-space vector y (3 floats)."""
        c, s = math.cos(state.z[2]), math.sin(state.z[2])
        out = []
        for t in state.arms:
            v = c * y[0] + s * y[1] - t.Y * y[2]
            out += (t.B[0] * v, t.B[1] * v, t.B[2] * v)
        return out

    def condition(self, state: ContactState) -> float:
        """Worst Frobenius-norm condition number ``||J_i||_F ||J_i^-1||_F`` of the two arms' 3x3 Jacobians
        at the state's joint angles (as :meth:`ClosedChain.condition`); infinite at ``sin q_i2 = 0``."""
        worst = 0.0
        for k, t in zip(self.arms.constants, state.arms):
            if t.sin_q2 == 0.0:
                return math.inf
            jinv = jacobian_inverse_phi_arm(k, t.c1, t.s1, t.c2, t.s2, t.c3, t.s3, t.sin_q2)
            product = condition_product(k, t.c1, t.s1, t.c2, t.s2, t.c3, t.s3, jinv)
            if product > worst:
                worst = product
        return math.sqrt(worst)

    def wrench_floats(self, state: ContactState, zddot: tuple) -> list[float]:
        """Wrenches of the hands on the object (6 floats: arm 1 fx, fy, m, then arm 2), N and N m, from the
        contact forces ``f_c = E^+ (M_0 zddot + G_0)``; the moments are 0."""
        Fz = self.body.wrench_floats(zddot)
        Ep = state.Ep
        f = [Ep[3 * r] * Fz[0] + Ep[3 * r + 1] * Fz[1] + Ep[3 * r + 2] * Fz[2] for r in range(4)]
        c, s = math.cos(state.z[2]), math.sin(state.z[2])
        return [f[0] * c + f[1] * s, f[0] * s - f[1] * c, 0.0, -f[2] * c + f[3] * s, -f[2] * s - f[3] * c, 0.0]

    def derivative(self, state: ContactState, tau_net: list[float]) -> tuple:
        """``xdot = [zdot, zddot, qdot]`` (12 floats) at ``state``."""
        t1, t2 = state.arms
        return (*state.dz, *self.zddot(state, tau_net), *t1.dq, *t2.dq)

    # ------------------------------------------------------------------ array interface
    def initial_joint_angles(self, z: np.ndarray) -> tuple:
        """Joint angles (6 floats) placing each hand at its grasp point and hand angle for pose z (3,), by
        the rigid grasp's inverse kinematics (``initial.q`` None). Raises UnreachablePoseError."""
        return tuple(ClosedChain(self.params).configuration(np.asarray(z, dtype=float)).reshape(6).tolist())

    def terms(self, z: np.ndarray, dz: np.ndarray, q: np.ndarray | None = None) -> ContactState:
        """All torque-independent terms at z (3,), dz (3,) and the measured joint angles q (6,)."""
        if q is None:
            raise ValueError("the point-contact model needs the joint angles q (6,): they are states of their own")
        return self.evaluate(tuple(np.asarray(z, dtype=float).tolist()), tuple(np.asarray(dz, dtype=float).tolist()),
                             tuple(np.asarray(q, dtype=float).reshape(6).tolist()))

    def joint_rates(self, terms: ContactState, y: np.ndarray) -> np.ndarray:
        """``A y`` (2, 3), rad/s, for an object-space vector y (3,)."""
        return np.array(self.joint_rates_floats(terms, tuple(np.asarray(y, dtype=float).tolist()))).reshape(2, 3)

    def reference_torques(self, terms: ContactState, dz_r: np.ndarray, ddz_r: np.ndarray) -> np.ndarray:
        """``H (A zddot_r + Adot zdot_r) + C A zdot_r + G`` (2, 3), N m, with Ydot_i kept (the authors'
        controller): with :meth:`contact_torques` of ``M_0 zddot_r + G_0`` it is ``Hp zddot_r + Cp zdot_r + Gp``."""
        v0, v1, v2 = np.asarray(dz_r, dtype=float).tolist()
        w0, w1, w2 = np.asarray(ddz_r, dtype=float).tolist()
        c, s = math.cos(terms.z[2]), math.sin(terms.z[2])
        omega = terms.dz[2]
        out = []
        for t in terms.arms:
            ar = c * v0 + s * v1 - t.Y * v2                       # a_i zdot_r
            aa = c * w0 + s * w1 - t.Y * w2                       # a_i zddot_r
            da = omega * (c * v1 - s * v0) - t.dY * v2            # adot_i zdot_r
            u = aa + da - t.beta * ar                             # A_i zddot_r + Adot_i zdot_r = B_i u
            CB = _mat3_vec(t.C, *t.B)
            out += (t.HB[0] * u + CB[0] * ar + t.G[0], t.HB[1] * u + CB[1] * ar + t.G[1],
                    t.HB[2] * u + CB[2] * ar + t.G[2])
        return np.array(out).reshape(2, 3)

    def contact_torques(self, terms: ContactState, F_z: np.ndarray) -> np.ndarray:
        """``BT E^+ F_z`` (2, 3), N m: the joint torques of the least-norm contact forces whose total on the
        object is ``F_z`` (3,), (N, N, N m)."""
        f0, f1, f2 = np.asarray(F_z, dtype=float).tolist()
        P = terms.P
        return np.array([P[3 * i] * f0 + P[3 * i + 1] * f1 + P[3 * i + 2] * f2 for i in range(6)]).reshape(2, 3)

    def acceleration(self, terms: ContactState, tau_net: np.ndarray) -> np.ndarray:
        """The plant's object acceleration zddot (3,) for ``tau_net`` (2, 3) or (6,), N m."""
        return np.array(self.zddot(terms, np.asarray(tau_net, dtype=float).reshape(6).tolist()))

    def matrices(self, terms: ContactState, keep_dY: bool = True) -> dict[str, np.ndarray]:
        """The documented arrays at ``terms``: A (6, 3), Adot (6, 3) (``keep_dY``: the controller's, else the
        plant's), BT (6, 4), E (3, 4), E_pinv (4, 3), Hp (6, 3), Cp (6, 3), Gp (6,), H, C (6, 6), G (6,)."""
        c, s = math.cos(terms.z[2]), math.sin(terms.z[2])
        omega = terms.dz[2]
        A, Ad, BT = np.zeros((6, 3)), np.zeros((6, 3)), np.zeros((6, 4))
        H, C, G = np.zeros((6, 6)), np.zeros((6, 6)), np.zeros(6)
        for a, t in enumerate(terms.arms):
            B, av = np.array(t.B), np.array([c, s, -t.Y])
            dav = np.array([-s * omega, c * omega, -(t.dY if keep_dY else 0.0)])
            rows = slice(3 * a, 3 * a + 3)
            A[rows] = np.outer(B, av)
            Ad[rows] = np.outer(B, dav - t.beta * av)
            BT[rows, 2 * a] = t.JB if a == 0 else np.negative(t.JB)
            BT[rows, 2 * a + 1] = t.JT
            H[rows, rows] = np.reshape(t.H, (3, 3))
            C[rows, rows] = np.reshape(t.C, (3, 3))
            G[rows] = t.G
        Ep = np.reshape(terms.Ep, (4, 3))
        M0, G0 = self.body.H_z, self.body.g_z
        return {"A": A, "Adot": Ad, "BT": BT, "E": np.reshape(terms.E, (3, 4)), "E_pinv": Ep,
                "Hp": H @ A + BT @ Ep @ M0, "Cp": C @ A + H @ Ad, "Gp": G + BT @ Ep @ G0, "H": H, "C": C, "G": G}
