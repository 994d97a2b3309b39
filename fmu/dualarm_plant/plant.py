"""The plant as a stepping model: state, held inputs, outputs. The FMU slave wraps this class.

State ``x = [z, dz]`` (6,). Between communication points the torques are held and
the state is advanced by fixed-step RK4 (``IntegratorSettings.step``). A step that
fails (non-finite input, unreachable or singular pose) raises a ``PlantError`` and
leaves the state as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .closed_chain import ChainTerms, ClosedChain
from .errors import NonFiniteError, PlantError, SingularPoseError
from .integrator import rk4_step
from .params import PlantConfig


@dataclass(frozen=True)
class PlantState:
    """Everything that determines the plant's future and its outputs.

    Attributes
    ----------
    t : s
    x : (6,)  ``[z, dz]``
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
        self.chain = ClosedChain(self.config.params)
        self.reset()

    def reset(self) -> None:
        """Return to the initial state at t = 0 with zero torques."""
        init = self.config.initial
        x = np.array([*init.z, *init.dz], dtype=float)
        zeros = np.zeros(6)
        self._commit(PlantState(t=0.0, x=x, tau=zeros, tau_d=zeros))

    @property
    def time(self) -> float:
        """Current time, s."""
        return self._state.t

    def get_state(self) -> PlantState:
        """A snapshot of the whole state (immutable; arrays are copies)."""
        s = self._state
        return PlantState(t=s.t, x=s.x.copy(), tau=s.tau.copy(), tau_d=s.tau_d.copy())

    def set_state(self, state: PlantState) -> None:
        """Restore a snapshot from ``get_state``; outputs are recomputed bit-identically."""
        self._commit(PlantState(t=float(state.t), x=np.array(state.x, dtype=float),
                                tau=np.array(state.tau, dtype=float),
                                tau_d=np.array(state.tau_d, dtype=float)))

    def outputs(self) -> PlantOutputs:
        """Outputs at the current time."""
        return self._outputs

    def step(self, tau: np.ndarray, tau_d: np.ndarray, h: float) -> None:
        """Advance by h seconds with joint torques tau (6,) and disturbances tau_d (6,), N m, held.

        Raises
        ------
        ValueError
            If h is not a positive finite number.
        NonFiniteError
            If an input is NaN or infinite, or the state becomes so.
        UnreachablePoseError, SingularPoseError
            If the motion takes an arm out of reach, or too close to a singular pose.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise ValueError(f"step size must be a positive finite number of seconds, got {h!r}")
        tau = np.array(tau, dtype=float).reshape(6)
        tau_d = np.array(tau_d, dtype=float).reshape(6)
        if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(tau_d))):
            raise NonFiniteError(f"non-finite input at t = {self.time:.6g} s: "
                                 f"tau = {tau.tolist()}, tau_d = {tau_d.tolist()}")
        net = (tau - tau_d).reshape(2, 3)
        chain = self.chain

        def derivative(x: np.ndarray) -> np.ndarray:
            terms = chain.terms(x[:3], x[3:])
            return np.concatenate([x[3:], chain.acceleration(terms, net)])

        n = max(1, math.ceil(h / self.config.integrator.step - 1e-9))
        dt = h / n
        x = self._state.x
        try:
            k1 = np.concatenate([x[3:], chain.acceleration(self._terms, net)])
            for k in range(n):
                x = rk4_step(derivative, x, dt, k1)
                if k + 1 < n:
                    k1 = derivative(x)
            if not np.all(np.isfinite(x)):
                raise NonFiniteError("the state became non-finite")
            self._commit(PlantState(t=self._state.t + h, x=x, tau=tau, tau_d=tau_d))
        except PlantError as error:
            raise type(error)(f"{error} (in the step from t = {self.time:.6g} s to {self.time + h:.6g} s)") from error

    def _commit(self, state: PlantState) -> None:
        """Make ``state`` current after computing its terms and outputs (which may raise)."""
        terms = self.chain.terms(state.x[:3], state.x[3:])
        condition = terms.condition()
        if condition > self.config.integrator.max_condition:
            raise SingularPoseError(
                f"arm Jacobian condition number {condition:.3g} exceeds "
                f"{self.config.integrator.max_condition:.3g} at t = {state.t:.6g} s, z = {state.x[:3].tolist()}")
        self._outputs = self._compute_outputs(terms, state, condition)
        self._terms = terms
        self._state = state

    def _compute_outputs(self, terms: ChainTerms, state: PlantState, condition: float) -> PlantOutputs:
        net = (state.tau - state.tau_d).reshape(2, 3)
        ddz = self.chain.acceleration(terms, net)
        F = self.chain.wrenches(terms, ddz, net).reshape(6)
        return PlantOutputs(z=state.x[:3].copy(), dz=state.x[3:].copy(), ddz=ddz,
                            q=terms.q.reshape(6), dq=terms.dq.reshape(6), F=F,
                            Fz=self.chain.body.wrench(ddz), condition=condition)

