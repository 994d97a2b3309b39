"""Fast terminal sliding-mode controller (FTSMC) of the paper, as ``docs/math.md`` states it.

- errors ``e_p = z_d - z``, ``edot_p = zdot_d - zdot``
- reference velocity (eq. 6) ``zdot_r = zdot_d + gamma e_p + beta sig^a(e_p)`` and
  ``zddot_r = zddot_d + gamma edot_p + beta a |e_p|^(a-1) edot_p``
- sliding variables ``s_0 = zdot - zdot_r`` (3), ``s = A s_0`` (6)
- ``qdot_r = A zdot_r``, ``qddot_r = A zddot_r + Adot zdot_r``; ``f_0 = H_0 qddot_r + C_0 qdot_r + G_0``
- desired object wrench ``F_z^d = H_z0 zddot_r + g_z0`` (``C_z = 0``), ``F^d = E^+ F_z^d``
- control law (eq. 21, dimensions fixed, ``sat`` for ``sgn``):
  ``tau = f_0 + Dhat + J_B^T E^+ (F_z^d - K_3 sat(s_0)) - K_1 s - K_2 sat(s)`` with ``Dhat = 0``.

All model terms come from the nominal model with nominal parameters (:func:`.nominal_model.nominal_chain`:
the plant's C kernel, or the Python ``ClosedChain`` without a compiler), as the products the law needs
(``joint_rates``: ``A y``; ``reference_torques``: ``f_0``; ``contact_torques``: ``J_B^T E^+ F``),
evaluated without building the matrices. With the point-contact grasp (``grasp: point_contact``) the nominal
model is the authors' (``PointContactChain``): ``f_0 + J_B^T E^+ F_z^d`` is then their
``Hp zddot_r + Cp zdot_r + Gp``, and with ``K2 = K3 = 0`` and ``exponent = 2`` the law is their code's
``tau = f_n + K_v A s`` (``DAR_SMC_controller_noAdap.m``) but for the term ``beta a |e|^(a-1) edot`` of
``zddot_r``, which their code writes ``beta a (a - 1) |e|`` (``reference_acceleration: authors`` selects it).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from dualarm_plant import PlantParams

from .base import Controller, ControllerSettings, Measurement, Reference, register
from .ftsmc_native import ftsmc_law
from .nominal_model import nominal_chain

Gain = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
PositiveGain = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
Exponent = Annotated[float, Field(ge=1.0, le=10.0, allow_inf_nan=False)]
Vec3 = tuple[Gain, Gain, Gain]
Vec6 = tuple[Gain, Gain, Gain, Gain, Gain, Gain]


def sat(x: np.ndarray, width: float) -> np.ndarray:
    """Boundary-layer saturation ``clip(x / width, -1, 1)``, the continuous stand-in for ``sign(x)``."""
    return np.minimum(np.maximum(x * (1.0 / width), -1.0), 1.0)   # np.clip costs twice as much here


def sig(e: np.ndarray | float, a: float) -> np.ndarray | float:
    """``sig^a(e) = |e|^a sign(e) = |e|^(a-1) e`` (a >= 1), element-wise on an array or on one float:
    the paper's ``e^(m/n)`` with odd m, n."""
    return abs(e) ** (a - 1.0) * e


def reference_velocity(e: np.ndarray | float, de: np.ndarray | float, dz_d: np.ndarray | float,
                       ddz_d: np.ndarray | float, gamma: np.ndarray | float, beta: np.ndarray | float,
                       a: float, authors: bool = False) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Reference velocity and acceleration of eq. 6 and its time derivative, element-wise.

    Every argument is either an array (3,) or the Python float of one coordinate (the controller's
    step works coordinate by coordinate on floats: cheaper than numpy calls on 3-vectors).

    Parameters
    ----------
    e, de : (3,)  ``e_p = z_d - z`` and ``edot_p``
    dz_d, ddz_d : (3,)  desired velocity and acceleration
    gamma, beta : (3,)  diagonal gains, 1/s and 1/s per unit^(a-1)
    a : exponent m/n, >= 1 (for a < 1 the derivative is unbounded at e = 0)
    authors : ``ddz_r`` as the authors' code has it (``DAR_SMC_controller_noAdap.m``:
        ``beta*alpha_s*(abs(e).*(alpha_s-1))``), ``zddot_d + gamma edot + beta a (a - 1) |e|``: not the
        derivative of ``dz_r`` (no ``edot`` in the last term, ``|e|`` for ``|e|^(a-1)``)

    Returns
    -------
    dz_r : (3,)  ``zdot_d + gamma e + beta sig^a(e)``
    ddz_r : (3,)  ``zddot_d + gamma edot + beta a |e|^(a-1) edot``
    """
    dz_r = dz_d + gamma * e + beta * sig(e, a)
    if authors:
        return dz_r, ddz_d + gamma * de + (a * beta) * ((a - 1.0) * abs(e))
    ddz_r = ddz_d + gamma * de + (a * beta) * abs(e) ** (a - 1.0) * de
    return dz_r, ddz_r


class FTSMCSettings(ControllerSettings):
    """Gains of FTSMC (paper section 4; K_2, K_3 and the boundary layers are our choice).

    Attributes
    ----------
    K1 : (6,)  ``K_s = K_1``, N m s/rad (100)
    gamma : (3,)  1/s (300, 600, 600)
    beta : (3,)  (100, 100, 150)
    exponent : a = m/n (5/3: odd m, n inside the paper's 1 < m/n < 2); at least 1, because
        ``zddot_r`` has ``|e|^(a-1)``, infinite at e = 0 (the start of every run) for a < 1
    K2 : (6,)  N m, switching gain on sat(s)
    K3 : (3,)  (N, N, N m), switching gain on sat(s_0)
    boundary_layer : width of sat(s), rad/s
    boundary_layer_0 : width of sat(s_0), (m/s, m/s, rad/s)
    reference_acceleration : "exact" (``zddot_r`` the derivative of ``zdot_r``, math.md) | "authors" (the
        authors' code's ``zddot_d + gamma edot + beta a (a - 1) |e|``, :func:`reference_velocity`)
    """

    K1: Vec6 = (100.0,) * 6
    gamma: Vec3 = (300.0, 600.0, 600.0)
    beta: Vec3 = (100.0, 100.0, 150.0)
    exponent: Exponent = 5.0 / 3.0
    K2: Vec6 = (5.0,) * 6
    K3: Vec3 = (50.0,) * 3
    boundary_layer: PositiveGain = 0.1
    boundary_layer_0: PositiveGain = 0.1
    reference_acceleration: Literal["exact", "authors"] = "exact"


@register("ftsmc")
class FTSMC(Controller):
    """The paper's FTSMC (eq. 21 with ``Dhat = 0`` and the nominal object model)."""

    Settings = FTSMCSettings
    signals = {"s": 6, "s_0": 3, "Fz_d": 3}

    def __init__(self, settings: FTSMCSettings, nominal: PlantParams, period: float) -> None:
        super().__init__(settings, nominal, period)
        self.chain = nominal_chain(nominal)
        st = settings
        self._K1 = np.array(st.K1).reshape(2, 3)
        self._K2 = np.array(st.K2).reshape(2, 3)
        self._K3 = np.array(st.K3)
        self._gamma = [float(v) for v in st.gamma]
        self._beta = [float(v) for v in st.beta]
        self._authors = st.reference_acceleration == "authors"
        #: the law in C on the C nominal model (:mod:`.ftsmc_native`), None: in Python (no compiler)
        self.law = ftsmc_law(self.chain, st)

    def step(self, t: float, meas: Measurement, ref: Reference) -> np.ndarray:
        """Joint torques tau (6,), N m, by eq. 21."""
        terms, e, de, dz_r, ddz_r, s_0, s = self._sliding(meas, ref)
        Dhat, Fz_d = self._estimates(meas, ref, e, de, dz_r, ddz_r, s, s_0)
        tau = self._torques(terms, dz_r, ddz_r, s_0, s, Dhat, Fz_d)
        self._record(s, s_0, Dhat, Fz_d)
        return tau

    def _torques(self, terms, dz_r: list[float], ddz_r: list[float], s_0: np.ndarray, s: np.ndarray,
                 Dhat: np.ndarray | float, Fz_d: np.ndarray) -> np.ndarray:
        """Eq. 21: ``tau = J_B^T E^+ (F_z^d - K_3 sat(s_0)) + f_0 + Dhat - K_1 s - K_2 sat(s)`` (6,), N m."""
        if self.law is not None:
            return self.law.torques(Dhat, Fz_d)
        st, chain = self.settings, self.chain
        tau = chain.contact_torques(terms, Fz_d - self._K3 * sat(s_0, st.boundary_layer_0))   # J_B^T E^+ (...)
        tau += chain.reference_torques(terms, dz_r, ddz_r) + Dhat - self._K1 * s - self._K2 * sat(s, st.boundary_layer)
        return tau.reshape(6)

    def _sliding(self, meas: Measurement, ref: Reference) -> tuple:
        """The model terms at the measurement and the signals of eqs. 6, 9 and 16: ``(terms, e, de, dz_r, ddz_r,
        s_0, s)``, with ``e, de, dz_r, ddz_r`` 3 Python floats each (cheaper than numpy calls on 3-vectors),
        ``s_0`` (3,) and ``s = A s_0`` (2, 3) arrays. With the C law, ``terms`` is its buffer, valid until its
        next call."""
        if self.law is not None:
            return self.law.sliding(meas.z, meas.dz, meas.q, ref.z_d, ref.dz_d, ref.ddz_d)
        terms = self.chain.terms(meas.z, meas.dz, meas.q)
        e, de, dz_r, ddz_r = [], [], [], []               # object-space signals, coordinate by coordinate
        for z_i, dz_i, z_d, dz_d, ddz_d, gamma, beta in zip(meas.z.tolist(), meas.dz.tolist(), ref.z_d.tolist(),
                                                             ref.dz_d.tolist(), ref.ddz_d.tolist(), self._gamma,
                                                             self._beta):
            e_i, de_i = z_d - z_i, dz_d - dz_i
            v, w = reference_velocity(e_i, de_i, dz_d, ddz_d, gamma, beta, self.settings.exponent, self._authors)
            e.append(e_i)
            de.append(de_i)
            dz_r.append(v)
            ddz_r.append(w)
        s_0 = meas.dz - np.array(dz_r)
        s = self.chain.joint_rates(terms, s_0)             # A s_0 = qdot - qdot_r, (2, 3)
        return terms, e, de, dz_r, ddz_r, s_0, s

    def _estimates(self, meas: Measurement, ref: Reference, e: list[float], de: list[float], dz_r: list[float],
                   ddz_r: list[float], s: np.ndarray, s_0: np.ndarray) -> tuple[np.ndarray | float, np.ndarray]:
        """``Dhat`` (2, 3) N m, zero for FTSMC, and ``F_z^d`` (3,): the nominal object model
        ``H_z0 zddot_r + g_z0`` (eq. 7, ``C_z = 0``). ``e, de, dz_r, ddz_r``: 3 floats each; ``s`` (2, 3)
        and ``s_0`` (3,) arrays."""
        return 0.0, np.array(self.chain.body.wrench_floats(ddz_r))    # ddz_r is floats: no array round trip

    def _record(self, s: np.ndarray, s_0: np.ndarray, Dhat: np.ndarray | float, Fz_d: np.ndarray) -> None:
        d = self._diagnostics
        d[0:6] = s.reshape(6)
        d[6:9] = s_0
        d[9:12] = Fz_d
