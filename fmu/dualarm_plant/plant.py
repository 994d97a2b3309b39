"""The plant as a stepping model: state, held inputs, outputs. The FMU slave wraps this class.

State ``x = [z, dz]`` (6,) for the rigid grasp (joint angles by inverse kinematics), ``x = [z, dz, q]``
(12,) for the point contact (``point_contact.py``: the joint angles are states of their own). Between
communication points the torques are held and the state is advanced by fixed-step RK4
(``IntegratorSettings.step``). A step that
fails (non-finite input, unreachable or singular pose) raises a ``PlantError`` and
leaves the state as it was. The step runs on Python floats; outputs are assembled
as arrays only when :meth:`Plant.outputs` asks for them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .closed_chain import ChainState, ClosedChain
from .errors import NonFiniteError, PlantError, SingularPoseError
from .integrator import rk4_state_step, rk4_step
from .params import PlantConfig
from .point_contact import ContactState, PointContactChain


@dataclass(frozen=True)
class PlantState:
    """Everything that determines the plant's future and its outputs.

    Attributes
    ----------
    t : s
    x : (6,)  ``[z, dz]`` (rigid grasp), or (12,)  ``[z, dz, q]`` (point contact)
    tau, tau_d : (6,), N m  torques held since the last step (they set the outputs ddz and F)
    """

    t: float
    x: np.ndarray
    tau: np.ndarray
    tau_d: np.ndarray


@dataclass(frozen=True)
class PlantOutputs:
    """Outputs at the current time, with the held torques.

    Attributes
    ----------
    z, dz, ddz : (3,)  object pose (m, m, rad), velocity, acceleration
    q, dq : (6,)  joint angles (rad) and rates (rad/s), arm 1 then arm 2
    F : (6,)  contact wrenches on the object, arm 1 (fx N, fy N, m N m) then arm 2
    Fz : (3,)  total wrench at the object centre, ``E F``
    condition : 1  worst arm Jacobian condition number (Frobenius norm)
    """

    z: np.ndarray
    dz: np.ndarray
    ddz: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    F: np.ndarray
    Fz: np.ndarray
    condition: float


class Plant:
    """Two arms and an object, stepped with torques held between calls.

    Parameters
    ----------
    config : PlantConfig
        Physical parameters, initial state, integrator settings.

    Raises
    ------
    PlantError
        From the constructor and ``reset`` if the initial pose is unreachable or singular.
    """

    def __init__(self, config: PlantConfig | None = None) -> None:
        self.config = config if config is not None else PlantConfig()
        params = self.config.params
        self.chain = PointContactChain(params) if params.point_contact else ClosedChain(params)
        self.state_size = 12 if params.point_contact else 6
        self._max_condition = float(self.config.integrator.max_condition)
        self._max_step = float(self.config.integrator.step)
        self.reset()

    def reset(self) -> None:
        """Return to the initial state at t = 0 with zero torques."""
        init = self.config.initial
        x = tuple(float(v) for v in (*init.z, *init.dz))
        if self.state_size == 12:
            x += tuple(float(v) for v in init.q) if init.q is not None else self.chain.initial_joint_angles(init.z)
        self._commit(0.0, x, [0.0] * 6, [0.0] * 6, None)

    @property
    def time(self) -> float:
        """Current time, s."""
        return self._t

    def get_state(self) -> PlantState:
        """A snapshot of the whole state (immutable; arrays are copies)."""
        return PlantState(t=self._t, x=np.array(self._x), tau=np.array(self._tau), tau_d=np.array(self._tau_d))

    def set_state(self, state: PlantState) -> None:
        """Restore a snapshot from ``get_state``; outputs are recomputed bit-identically.

        Raises ValueError if ``state.x`` does not have :attr:`state_size` entries, and as ``step`` if the
        state is refused.
        """
        x = np.asarray(state.x, dtype=float).ravel()
        if x.size != self.state_size:
            raise ValueError(f"this plant's state has {self.state_size} entries, got {x.size}")
        self._commit(float(state.t), tuple(x.tolist()), np.asarray(state.tau, dtype=float).reshape(6).tolist(),
                     np.asarray(state.tau_d, dtype=float).reshape(6).tolist(), None)

    def outputs(self) -> PlantOutputs:
        """Outputs at the current time (computed on the first call after a step)."""
        if self._outputs is None:
            flat = np.array(self.output_floats())
            self._outputs = PlantOutputs(z=flat[0:3], dz=flat[3:6], ddz=flat[6:9], q=flat[9:15], dq=flat[15:21],
                                         F=flat[21:27], Fz=flat[27:30], condition=self._condition)
        return self._outputs

    def step(self, tau: np.ndarray, tau_d: np.ndarray, h: float) -> None:
        """Advance by h seconds with joint torques tau (6,) and disturbances tau_d (6,), N m, held.

        Raises
        ------
        ValueError
            If h is not a positive finite number, or an input does not have 6 entries.
        NonFiniteError
            If an input is NaN or infinite, or the state becomes so.
        UnreachablePoseError, SingularPoseError
            If the motion takes an arm out of reach, or too close to a singular pose.
        """
        self.step_floats(np.asarray(tau, dtype=float).ravel().tolist(), np.asarray(tau_d, dtype=float).ravel().tolist(),
                         h)

    def step_floats(self, tau: list[float], tau_d: list[float], h: float) -> None:
        """:meth:`step` for inputs that are already Python floats: tau and tau_d, lists of 6, N m.

        For callers that hold the inputs as floats (the FMU slave gets them so from its host);
        no numpy conversion and no copy: the plant keeps the two lists as its held inputs, so
        pass lists that nothing changes afterwards. Raises as :meth:`step`.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step size must be a positive finite number of seconds, got {h!r}")
        if len(tau) != 6 or len(tau_d) != 6:
            raise ValueError(f"tau and tau_d need 6 entries, got {len(tau)} and {len(tau_d)}")
        # Any NaN or infinite input makes its entry of tau - tau_d NaN or infinite.
        net = [a - b for a, b in zip(tau, tau_d)]
        if not all(map(math.isfinite, net)):
            raise NonFiniteError(f"non-finite input at t = {self._t:.6g} s: tau = {tau}, tau_d = {tau_d}")
        n = max(1, math.ceil(h / self._max_step - 1e-9))
        dt = h / n
        x, state = self._x, self._chain_state
        try:
            advance = self._advance_contact if self.state_size == 12 else self._advance_rigid
            x, state = advance(x, state, net, dt, n)
            self._commit(self._t + h, x, tau, tau_d, state)
        except PlantError as error:
            raise type(error)(f"{error} (in the step from t = {self._t:.6g} s to {self._t + h:.6g} s)") from error

    def _advance_rigid(self, x: tuple, state: ChainState, net: list[float], dt: float, n: int):
        """n RK4 steps of dt of the rigid grasp's ``[z, dz]``; the new x and its chain state."""
        chain = self.chain
        evaluate, zddot = chain.evaluate, chain.zddot

        def acceleration(x: float, y: float, theta: float, dx: float, dy: float, omega: float):
            return zddot(evaluate(x, y, theta, dx, dy, omega), net)

        z, dz = x[:3], x[3:]
        for _ in range(n):
            z, dz = rk4_step(acceleration, z, dz, dt, zddot(state, net))
            if not all(map(math.isfinite, z + dz)):
                raise NonFiniteError("the state became non-finite")
            state = evaluate(*z, *dz)
        return z + dz, state

    def _advance_contact(self, x: tuple, state: ContactState, net: list[float], dt: float, n: int):
        """n RK4 steps of dt of the point contact's ``[z, dz, q]``; the new x and its state."""
        chain = self.chain

        def derivative(x_: tuple) -> tuple:
            return chain.derivative(chain.evaluate(x_[:3], x_[3:6], x_[6:]), net)

        for _ in range(n):
            x = rk4_state_step(derivative, x, dt, chain.derivative(state, net))
            if not all(map(math.isfinite, x)):
                raise NonFiniteError("the state became non-finite")
            state = chain.evaluate(x[:3], x[3:6], x[6:])
        return x, state

    def _evaluate(self, x: tuple) -> ChainState | ContactState:
        if self.state_size == 12:
            return self.chain.evaluate(x[:3], x[3:6], x[6:])
        return self.chain.evaluate(*x)

    def _commit(self, t: float, x: tuple, tau: list, tau_d: list, state: ChainState | ContactState | None) -> None:
        """Make the state current after evaluating the model there and checking its conditioning (may raise)."""
        if state is None:
            state = self._evaluate(x)
        condition = self.chain.condition(state)
        if not condition <= self._max_condition:
            raise SingularPoseError(
                f"arm Jacobian condition number {condition:.3g} exceeds {self._max_condition:.3g} "
                f"at t = {t:.6g} s, z = {list(x[:3])}")
        self._t, self._x, self._z, self._dz, self._tau, self._tau_d = t, x, x[:3], x[3:6], tau, tau_d
        self._chain_state, self._condition, self._outputs = state, condition, None

    def output_floats(self) -> list[float]:
        """The outputs at the current time as 31 Python floats: :class:`PlantOutputs`' fields in order.

        z (3), dz (3), ddz (3), q (6), dq (6), F (6), Fz (3), condition (1), units as there.
        Computed on each call, no numpy: for callers that pass the outputs on as numbers (the FMU
        slave); :meth:`outputs` holds the same values as arrays.
        """
        chain, state = self.chain, self._chain_state
        net = [a - b for a, b in zip(self._tau, self._tau_d)]
        ddz = chain.zddot(state, net)
        if self.state_size == 12:
            arm1, arm2 = state.arms
            return [*self._z, *self._dz, *ddz, *state.q, *arm1.dq, *arm2.dq, *chain.wrench_floats(state, ddz),
                    *chain.body.wrench_floats(ddz), self._condition]
        arm1, arm2 = state.arms
        omega = self._dz[2]
        return [
            *self._z, *self._dz, *ddz,
            arm1.q1, arm1.q2, arm1.q3, arm2.q1, arm2.q2, arm2.q3,
            # qdot = T^-1 phidot
            arm1.dphi1, arm1.dphi2 - arm1.dphi1, omega - arm1.dphi2,
            arm2.dphi1, arm2.dphi2 - arm2.dphi1, omega - arm2.dphi2,
            *chain.wrench_floats(state, ddz, net),
            *chain.body.wrench_floats(ddz),
            self._condition]
