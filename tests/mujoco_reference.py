"""An independent model of the dual-arm closed chain, built on MuJoCo, for tests.

Nothing here uses the plant package's dynamics: MuJoCo supplies the 9x9 mass
matrix of the open tree (two 3R arms and a free planar object), its bias forces
(Coriolis, centrifugal and gravity), and the site Jacobians of the grasps; the
rigid grasps are imposed as a hard constraint by solving the KKT system

    [ M    Jc^T ] [ nuddot ]   [ f - bias       ]
    [ Jc    0   ] [ lambda ] = [ -Jcdot nudot    ]

with generalized coordinates ``nu = [q_1 (3), q_2 (3), x, y, theta]`` and the
constraint ``c(nu) = hand pose - object grasp-site pose = 0`` (x, y, angle per
arm). ``lambda`` is then each arm's wrench on the object, ``F``.

Only the initial joint angles come from the plant package (its inverse
kinematics picks the elbow branch); :func:`simulate_reference` checks them
against MuJoCo's own site positions before it integrates.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from dualarm_plant import ClosedChain, PlantParams

#: MuJoCo site names of the hands and of the object's grasp points, per arm.
HAND_SITES = ("hand1", "hand2")
GRASP_SITES = ("grasp1", "grasp2")


def _arm_xml(arm: int, params: PlantParams) -> str:
    """Nested bodies of one planar 3R arm: hinges about z, explicit link inertials."""
    lengths = params.link_lengths[arm]
    bx, by = params.bases[arm]
    xml, close = "", ""
    pos = f"{bx!r} {by!r} 0"
    for j in range(3):
        m, lc, inertia = params.link_masses[arm][j], params.link_com[arm][j], params.link_inertias[arm][j]
        # Only the z inertia acts in planar motion; x and y are set equal to it to keep
        # the inertia physically valid (triangle inequality) and the principal axes on z.
        xml += (f'<body name="arm{arm + 1}_link{j + 1}" pos="{pos}">'
                f'<joint name="arm{arm + 1}_q{j + 1}" type="hinge" axis="0 0 1"/>'
                f'<inertial pos="{lc!r} 0 0" mass="{m!r}" diaginertia="{inertia!r} {inertia!r} {inertia!r}"/>')
        close += "</body>"
        pos = f"{lengths[j]!r} 0 0"
    xml += f'<site name="hand{arm + 1}" pos="{lengths[2]!r} 0 0"/>' + close
    return xml


def arm_xml(params: PlantParams, arms: tuple[int, ...] = (0, 1), with_object: bool = True) -> str:
    """MJCF of the chosen arms (0-based) and, optionally, the object on slide x, slide y, hinge z."""
    io = params.object_inertia
    body = ""
    if with_object:
        sites = "".join(
            f'<site name="grasp{i + 1}" pos="{params.grasp_points[i][0]!r} {params.grasp_points[i][1]!r} 0" '
            f'euler="0 0 {params.hand_angles[i]!r}"/>' for i in range(2))
        body = ('<body name="object">'
                '<joint name="obj_x" type="slide" axis="1 0 0"/>'
                '<joint name="obj_y" type="slide" axis="0 1 0"/>'
                '<joint name="obj_theta" type="hinge" axis="0 0 1"/>'
                f'<inertial pos="0 0 0" mass="{params.object_mass!r}" diaginertia="{io!r} {io!r} {io!r}"/>'
                f'{sites}</body>')
    return ('<mujoco model="dualarm_reference">'
            f'<option gravity="0 {-params.gravity!r} 0" integrator="RK4">'
            '<flag contact="disable" constraint="disable"/></option>'
            '<compiler angle="radian" autolimits="true"/>'
            f'<worldbody>{"".join(_arm_xml(a, params) for a in arms)}{body}</worldbody></mujoco>')


class MujocoChain:
    """The dual-arm closed chain with MuJoCo's open-tree dynamics and a KKT grasp constraint.

    Parameters
    ----------
    params : PlantParams
    """

    def __init__(self, params: PlantParams) -> None:
        self.params = params
        self.model = mujoco.MjModel.from_xml_string(arm_xml(params))
        self.data = mujoco.MjData(self.model)
        assert self.model.nv == 9
        self.hand_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n) for n in HAND_SITES]
        self.grasp_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, n) for n in GRASP_SITES]

    def load(self, nu: np.ndarray, dnu: np.ndarray) -> None:
        """Set ``nu``, ``nudot`` (9,) and run MuJoCo's position and velocity stages (kinematics, M, bias)."""
        d = self.data
        d.qpos[:] = nu
        d.qvel[:] = dnu
        mujoco.mj_fwdPosition(self.model, d)
        mujoco.mj_fwdVelocity(self.model, d)

    def _site_rows(self, site: int, dot: bool) -> np.ndarray:
        """Planar rows (x, y, angle about z) of a site's Jacobian, or of its time derivative: (3, 9)."""
        m, d = self.model, self.data
        jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
        if dot:
            mujoco.mj_jacDot(m, d, jacp, jacr, d.site_xpos[site].copy(), m.site_bodyid[site])
        else:
            mujoco.mj_jacSite(m, d, jacp, jacr, site)
        return np.vstack([jacp[0], jacp[1], jacr[2]])

    def mass_matrix(self, nu: np.ndarray) -> np.ndarray:
        """MuJoCo's 9x9 mass matrix of the open tree at ``nu``."""
        self.load(nu, np.zeros(9))
        M = np.zeros((9, 9))
        mujoco.mj_fullM(self.model, self.data, M)
        return M

    def constraint(self, nu: np.ndarray) -> np.ndarray:
        """Grasp constraint residual (6,): hand minus grasp-site position (m) and angle (rad), per arm."""
        self.load(nu, np.zeros(9))
        d = self.data
        out = []
        for hand, grasp in zip(self.hand_ids, self.grasp_ids):
            rh, rg = d.site_xmat[hand].reshape(3, 3), d.site_xmat[grasp].reshape(3, 3)
            rel = rg.T @ rh                                # rotation of hand relative to grasp site
            out += [*(d.site_xpos[hand][:2] - d.site_xpos[grasp][:2]), np.arctan2(rel[1, 0], rel[0, 0])]
        return np.array(out)

    def constraint_jacobian(self) -> tuple[np.ndarray, np.ndarray]:
        """``Jc`` (6, 9) and ``Jcdot`` (6, 9) at the loaded state."""
        Jc = np.vstack([self._site_rows(h, False) - self._site_rows(g, False)
                        for h, g in zip(self.hand_ids, self.grasp_ids)])
        Jcdot = np.vstack([self._site_rows(h, True) - self._site_rows(g, True)
                           for h, g in zip(self.hand_ids, self.grasp_ids)])
        return Jc, Jcdot

    def forward(self, nu: np.ndarray, dnu: np.ndarray, tau_net: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constrained accelerations ``nuddot`` (9,) and wrenches on the object ``F`` (6,).

        ``tau_net`` (6,): joint torques minus disturbance torques, N m.
        """
        self.load(nu, dnu)
        m, d = self.model, self.data
        M = np.zeros((9, 9))
        mujoco.mj_fullM(m, d, M)
        Jc, Jcdot = self.constraint_jacobian()
        f = np.zeros(9)
        f[:6] = tau_net
        kkt = np.zeros((15, 15))
        kkt[:9, :9] = M
        kkt[:9, 9:] = Jc.T
        kkt[9:, :9] = Jc
        rhs = np.concatenate([f - d.qfrc_bias, -Jcdot @ dnu])
        sol = np.linalg.solve(kkt, rhs)
        # The constraint force on arm i's joints is -J_i^T lambda_i and on the object W_i^T lambda_i
        # (Jc's object columns are -W_i): lambda_i is arm i's wrench on the object, F_i.
        return sol[:9], sol[9:]

    def initial_state(self, z0: np.ndarray, dz0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``nu``, ``nudot`` (9,) for object pose z0 and velocity dz0, with the grasps closed.

        Joint angles come from the plant's inverse kinematics (the elbow branch), checked
        against MuJoCo's site poses; joint rates solve ``Jc nudot = 0`` with MuJoCo's Jacobians.
        """
        q = ClosedChain(self.params).configuration(np.asarray(z0, dtype=float)).reshape(6)
        nu = np.concatenate([q, z0])
        residual = self.constraint(nu)
        if not np.max(np.abs(residual)) < 1e-12:
            raise AssertionError(f"initial grasp residual {residual} from the plant's IK")
        self.load(nu, np.zeros(9))
        Jc, _ = self.constraint_jacobian()
        dq = np.linalg.solve(Jc[:, :6], -Jc[:, 6:] @ np.asarray(dz0, dtype=float))
        return nu, np.concatenate([dq, dz0])


@dataclass(frozen=True)
class ReferenceTrajectory:
    """Samples of the reference model on the input grid.

    Attributes
    ----------
    t : (N,), s
    z, dz : (N, 3)  object pose (m, m, rad) and velocity
    q, dq : (N, 6)  joint angles (rad) and rates (rad/s)
    max_residual : float  largest grasp-constraint residual (m or rad) at the samples
    """

    t: np.ndarray
    z: np.ndarray
    dz: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    max_residual: float


def simulate_reference(tau_fn: Callable[[float], np.ndarray], tau_d_fn: Callable[[float], np.ndarray],
                       t_grid: np.ndarray, z0: np.ndarray, dz0: np.ndarray,
                       params: PlantParams | None = None, rtol: float = 1e-12,
                       atol: float = 1e-12) -> ReferenceTrajectory:
    """Integrate the MuJoCo/KKT model with inputs held piecewise constant on ``t_grid``.

    On ``[t_k, t_k+1)`` the torques are ``tau_fn(t_k)`` and ``tau_d_fn(t_k)`` (6,), N m
    (zero-order hold, as an FMU sees its inputs); each interval is integrated by
    scipy's DOP853 at tolerances ``rtol``, ``atol``.

    Parameters
    ----------
    tau_fn, tau_d_fn : callable ``t -> (6,)``, N m
    t_grid : (N,), s  increasing; samples are returned at these times
    z0, dz0 : (3,)  initial object pose and velocity
    params : PlantParams, optional  default ``PlantParams()``
    """
    chain = MujocoChain(params if params is not None else PlantParams())
    nu, dnu = chain.initial_state(np.asarray(z0, dtype=float), np.asarray(dz0, dtype=float))
    x = np.concatenate([nu, dnu])
    samples = [x]
    for t0, t1 in zip(t_grid[:-1], t_grid[1:]):
        net = np.asarray(tau_fn(t0), dtype=float) - np.asarray(tau_d_fn(t0), dtype=float)

        def rhs(_t: float, y: np.ndarray, net: np.ndarray = net) -> np.ndarray:
            return np.concatenate([y[9:], chain.forward(y[:9], y[9:], net)[0]])

        sol = solve_ivp(rhs, (t0, t1), x, method="DOP853", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(f"reference integration failed at t = {t0}: {sol.message}")
        x = sol.y[:, -1]
        samples.append(x)
    X = np.array(samples)
    residual = max(float(np.max(np.abs(chain.constraint(s[:9])))) for s in X)
    return ReferenceTrajectory(t=np.asarray(t_grid, dtype=float), z=X[:, 6:9], dz=X[:, 15:18],
                               q=X[:, :6], dq=X[:, 9:15], max_residual=residual)
