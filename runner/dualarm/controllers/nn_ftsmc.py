"""NN-FTSMC: FTSMC plus two adaptive RBF networks (paper eqs. 8, 18-19, 21, 26; ``docs/math.md``).

- arm network ``Dhat = What^T phi(xbar)`` (6) estimates ``D = Delta f + tau_d`` (eq. 18)
- object network ``F_z^d = W_0hat^T phi_0(x)`` (3), eq. 8, alone or on top of the nominal object model
- adaptation, signs derived from V (eq. 24) with ``W~ = W* - What`` (the stabilising ones):
  ``What_dot = -Gamma phi s^T``, ``W_0hat_dot = -Gamma_0 phi_0 s_0^T``;
  ``adaptation_sign = "printed"`` flips both (the paper's eq. 26 read with ``W~ = W* - What``),
  kept for the ablation.

The laws are integrated by forward Euler over the control period (:mod:`.integral_action`): the torque
of step k uses the weights of step k, then ``W <- W + period * What_dot(phi_k, s_k)``.

The paper does not name the networks' inputs: ``arm_inputs`` and ``object_inputs`` choose them
(``q_dq`` the measured joints, ``z_dz`` the measured object state, ``e_de`` the tracking errors,
``zd_dzd`` the reference, ``s`` the network's own sliding variable). ``constant_features`` holds
each network's features at their value at the first step (an ablation: the networks become integral
terms of gain ``Gamma ||phi_0||^2``, ``ftsmc_integral``'s law).
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from dualarm_plant import PlantParams

from .base import Measurement, Reference, register
from .ftsmc import FTSMC, FTSMCSettings
from .integral_action import SlidingIntegrand
from .rbf import RBFNetwork, RBFSettings

NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Inputs = Literal["q_dq", "z_dz", "e_de", "zd_dzd", "s"]


def input_size(inputs: str, network: Literal["arm", "object"]) -> int:
    """Dimension of a network's input (``s`` is the arm network's s (6) or the object network's s_0 (3))."""
    if inputs == "s":
        return 6 if network == "arm" else 3
    return 12 if inputs == "q_dq" else 6


class NetworksSettings(FTSMCSettings):
    """FTSMC gains plus the two networks' structure (the adaptation law is the subclass's).

    Attributes
    ----------
    rbf : RBFSettings  hidden layer of the arm network, and of the object network unless ``rbf_0``
        (N = 1000, centres in [-2, 2], width 30)
    rbf_0 : RBFSettings or None  hidden layer of the object network (None: ``rbf``)
    arm_inputs, object_inputs : each network's input: "q_dq" ``[q, qdot]`` (12) | "z_dz" ``[z, zdot]`` (6) |
        "e_de" ``[e_p, edot_p]`` (6) | "zd_dzd" ``[z_d, zdot_d]`` (6) | "s" the network's sliding variable
        (arm: s (6), object: s_0 (3)); default "q_dq" and "z_dz"
    object_wrench : "nominal+network" (``H_z0 zddot_r + g_z0 + W_0hat^T phi_0``, default) |
                    "network" (eq. 8 as printed, ``F_z^d = W_0hat^T phi_0``)
    constant_features : hold each network's features at their first step's value (ablation; False)
    """

    rbf: RBFSettings = Field(default_factory=RBFSettings)
    rbf_0: RBFSettings | None = None
    arm_inputs: Inputs = "q_dq"
    object_inputs: Inputs = "z_dz"
    object_wrench: Literal["network", "nominal+network"] = "nominal+network"
    constant_features: bool = False

    @model_validator(mode="after")
    def _dimensions(self) -> "NetworksSettings":
        self.rbf.check_inputs(input_size(self.arm_inputs, "arm"), f"the arm network ({self.arm_inputs})")
        (self.rbf_0 or self.rbf).check_inputs(input_size(self.object_inputs, "object"),
                                              f"the object network ({self.object_inputs})",
                                              "" if self.rbf_0 else "; give it its own rbf_0")
        return self


class NNFTSMCSettings(NetworksSettings):
    """The paper's adaptation law on top of :class:`NetworksSettings`.

    Attributes
    ----------
    Gamma, Gamma_0 : adaptation gains of the arm and object networks (200)
    adaptation_sign : "derived" (docs/math.md, stabilising) | "printed" (the paper's sign, ablation only)
    """

    Gamma: NonNegative = 200.0
    Gamma_0: NonNegative = 200.0
    adaptation_sign: Literal["derived", "printed"] = "derived"


@register("nn_ftsmc")
class NNFTSMC(FTSMC):
    """The paper's NN-FTSMC."""

    Settings = NNFTSMCSettings
    signals = {"s": 6, "s_0": 3, "Dhat": 6, "Fz_d": 3, "W_norm": 1, "W0_norm": 1}
    #: Settings scaled together by the stability predictor's gain search (``dualarm.stability``).
    adaptation_gains: tuple[str, ...] = ("Gamma", "Gamma_0")
    #: The update's gain is divided by ``||phi||^2`` (the robust variant's normalised law).
    normalised_gain: bool = False

    def __init__(self, settings: NetworksSettings, nominal: PlantParams, period: float) -> None:
        super().__init__(settings, nominal, period)
        n, n_0 = input_size(settings.arm_inputs, "arm"), input_size(settings.object_inputs, "object")
        self.arm_net = RBFNetwork(settings.rbf, n, 6)
        self.object_net = RBFNetwork(settings.rbf_0 or settings.rbf, n_0, 3)
        self.networks = (self.arm_net, self.object_net)
        self.integrand = self._integrand(settings)
        self._update_first = self.integrand.update_first
        self._held = False                  # constant_features: the networks keep the first step's features
        self._gains = self._adaptation_gains(settings)

    def _adaptation_gains(self, settings: NetworksSettings) -> tuple[float, float]:
        """The gains g of the paper's laws ``W += g phi u^T``: ``-Gamma h`` (derived sign) for each network."""
        sign = -1.0 if settings.adaptation_sign == "derived" else 1.0
        return sign * settings.Gamma * self.period, sign * settings.Gamma_0 * self.period

    def _integrand(self, settings: NetworksSettings) -> SlidingIntegrand:
        """The paper's: forward Euler, never gated."""
        return SlidingIntegrand("forward_euler", None)

    def reset(self) -> None:
        """Zero both networks' weights, forget held features and the integrand's memory."""
        super().reset()
        self.arm_net.reset()
        self.object_net.reset()
        self.integrand.reset()
        self._held = False

    def _estimates(self, meas: Measurement, ref: Reference, e: list[float], de: list[float], dz_r: list[float],
                   ddz_r: list[float], s: np.ndarray, s_0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Dhat = What^T phi(xbar)`` (2, 3) and ``F_z^d`` (3,), and one adaptation step of both networks
        (after the outputs, or before them if the integrand is trapezoidal; none while it is gated)."""
        st = self.settings
        x = None if self._held else self._inputs(st.arm_inputs, meas, ref, e, de, s)
        x0 = None if self._held else self._inputs(st.object_inputs, meas, ref, e, de, s_0)
        self._held = st.constant_features
        u, u_0 = self.integrand(s.reshape(6), s_0) or (None, None)
        (g, g_0), first, normalised = self._gains, self._update_first, self.normalised_gain
        Dhat = self.arm_net.step(x, u, g, first, normalised).reshape(2, 3)
        Fz_d = self.object_net.step(x0, u_0, g_0, first, normalised)
        if st.object_wrench == "nominal+network":
            Fz_d = Fz_d + super()._estimates(meas, ref, e, de, dz_r, ddz_r, s, s_0)[1]
        return Dhat, Fz_d

    def _inputs(self, which: str, meas: Measurement, ref: Reference, e: list[float], de: list[float],
                s: np.ndarray) -> list[float]:
        """One network's input as Python floats (``s``: that network's sliding variable)."""
        if which == "q_dq":
            return meas.q.tolist() + meas.dq.tolist()
        if which == "z_dz":
            return meas.z.tolist() + meas.dz.tolist()
        if which == "e_de":
            return e + de
        if which == "zd_dzd":
            return ref.z_d.tolist() + ref.dz_d.tolist()
        return s.reshape(-1).tolist()

    def network_features(self, meas: Measurement, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the features of :attr:`networks`, in order, at one measurement and reference (the held ones
        if ``constant_features`` and the controller has stepped since its reset); computing them is not a step."""
        if not self._held:
            _, e, de, _, _, s_0, s = self._sliding(meas, ref)
            st = self.settings
            self.arm_net.features(self._inputs(st.arm_inputs, meas, ref, e, de, s))
            self.object_net.features(self._inputs(st.object_inputs, meas, ref, e, de, s_0))
        return self.arm_net.phi.copy(), self.object_net.phi.copy()

    def integral_gains(self, features: tuple[np.ndarray, np.ndarray]) -> tuple[float, float]:
        """The gains with which each network's output at ``features`` integrates its sliding variable: the
        paper's law ``W += -Gamma h phi u^T`` moves ``phi^T W`` by ``-Gamma ||phi||^2 h u``."""
        phi, phi_0 = features
        st = self.settings
        return st.Gamma * float(phi @ phi), st.Gamma_0 * float(phi_0 @ phi_0)

    # The state of the stability predictor's linear model (``dualarm.stability``): the networks' outputs
    # at fixed features, for features that hardly change along the motion, and the integrand's memory.
    def linear_state(self, features: tuple[np.ndarray, ...]) -> np.ndarray:
        """``[W^T phi, W_0^T phi_0]`` (9,) at the given features (those of :meth:`network_features`), then the
        integrand's memory (:meth:`.SlidingIntegrand.linear_state`)."""
        return np.concatenate([phi @ net.weights for net, phi in zip(self.networks, features)]
                              + [self.integrand.linear_state()])

    def set_linear_state(self, state: np.ndarray, features: tuple[np.ndarray, ...]) -> None:
        """Weights ``W = phi d^T / ||phi||^2`` whose outputs at ``features`` are ``state[:9]``; the rest is the
        integrand's memory."""
        offset = 0
        for net, phi in zip(self.networks, features):
            m = net.weights.shape[1]
            net.weights[:] = np.outer(phi, state[offset:offset + m]) / float(phi @ phi)
            offset += m
        self.integrand.set_linear_state(state[offset:])

    def _record(self, s: np.ndarray, s_0: np.ndarray, Dhat: np.ndarray, Fz_d: np.ndarray) -> None:
        d = self._diagnostics
        d[0:6] = s.reshape(6)
        d[6:9] = s_0
        d[9:15] = Dhat.reshape(6)
        d[15:18] = Fz_d
        d[18] = self.arm_net.stepped_norm
        d[19] = self.object_net.stepped_norm
