"""NN-FTSMC: FTSMC plus two adaptive RBF networks (paper eqs. 8, 18-19, 21, 26; ``docs/math.md``).

- arm network ``Dhat = What^T phi(xbar)`` (6) estimates ``D = Delta f + tau_d`` (eq. 18)
- object network ``F_z^d = W_0hat^T phi_0(x)`` (3), eq. 8, alone or on top of the nominal object model
- adaptation, signs derived from V (eq. 24) with ``W~ = W* - What`` (the stabilising ones):
  ``What_dot = -Gamma phi s^T``, ``W_0hat_dot = -Gamma_0 phi_0 s_0^T``;
  ``adaptation_sign = "printed"`` flips both (the paper's eq. 26 read with ``W~ = W* - What``),
  kept for the ablation.

The laws are integrated by forward Euler over the control period: the torque of step k uses
the weights of step k, then ``W <- W + period * What_dot(phi_k, s_k)``.
"""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field

from dualarm_plant import PlantParams

from .base import Measurement, Reference, register
from .ftsmc import FTSMC, FTSMCSettings
from .rbf import RBFLayer, RBFNetwork, RBFSettings

NonNegative = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class NetworksSettings(FTSMCSettings):
    """FTSMC gains plus the two networks' structure (the adaptation law is the subclass's).

    Attributes
    ----------
    rbf : RBFSettings  hidden layer of both networks (N = 1000, centres in [-2, 2], width 30)
    arm_inputs : "q_dq"  xbar = [q, qdot] (12), measured joint angles and rates
    object_inputs : "z_dz" x = [z, zdot] (6) | "e_de" x = [e_p, edot_p] (6)
    object_wrench : "nominal+network" (``H_z0 zddot_r + g_z0 + W_0hat^T phi_0``, default) |
                    "network" (eq. 8 as printed, ``F_z^d = W_0hat^T phi_0``)
    """

    rbf: RBFSettings = Field(default_factory=RBFSettings)
    arm_inputs: Literal["q_dq"] = "q_dq"
    object_inputs: Literal["z_dz", "e_de"] = "z_dz"
    object_wrench: Literal["network", "nominal+network"] = "nominal+network"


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
    #: The torque of step k uses the weights updated with s_k (True) or those before the update (False).
    update_first = False

    def __init__(self, settings: NetworksSettings, nominal: PlantParams, period: float) -> None:
        super().__init__(settings, nominal, period)
        self.arm_net = RBFNetwork(settings.rbf, 12, 6)
        self.object_net = RBFNetwork(settings.rbf, 6, 3)
        self.layer = RBFLayer(settings.rbf, (12, 6))     # both networks' features in one evaluation
        self.networks = (self.arm_net, self.object_net)
        if isinstance(settings, NNFTSMCSettings):
            sign = -1.0 if settings.adaptation_sign == "derived" else 1.0
            self._arm_rate = sign * settings.Gamma * self.period       # What += rate * phi s^T
            self._object_rate = sign * settings.Gamma_0 * self.period

    def reset(self) -> None:
        """Zero both networks' weights."""
        super().reset()
        self.arm_net.reset()
        self.object_net.reset()

    def _estimates(self, meas: Measurement, e: list[float], de: list[float], dz_r: list[float], ddz_r: list[float],
                   s: np.ndarray, s_0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``Dhat = What^T phi(xbar)`` (2, 3) and ``F_z^d`` (3,), and one adaptation step of both networks
        (after the outputs, or before them if ``update_first``)."""
        phi, phi_0 = self._features(meas, e, de)
        if self.update_first:
            self._adapt(phi, phi_0, s, s_0)
        Dhat = self.arm_net.output(phi).reshape(2, 3)
        Fz_d = self.object_net.output(phi_0)
        if not self.update_first:
            self._adapt(phi, phi_0, s, s_0)
        if self.settings.object_wrench == "nominal+network":
            Fz_d = Fz_d + super()._estimates(meas, e, de, dz_r, ddz_r, s, s_0)[1]
        return Dhat, Fz_d

    def _adapt(self, phi: np.ndarray, phi_0: np.ndarray, s: np.ndarray, s_0: np.ndarray) -> None:
        """One forward-Euler step of the paper's laws: ``W += -Gamma h phi s^T`` (derived sign)."""
        self.arm_net.adapt(phi, s.reshape(6), self._arm_rate)
        self.object_net.adapt(phi_0, s_0, self._object_rate)

    def _features(self, meas: Measurement, e: list[float], de: list[float]) -> tuple[np.ndarray, np.ndarray]:
        """Features ``phi(xbar)`` (N,) and ``phi_0(x)`` (N,) of the arm and object networks (arrays reused by
        the next call); ``e``, ``de``: 3 floats each."""
        x = meas.q.tolist() + meas.dq.tolist()
        x0 = meas.z.tolist() + meas.dz.tolist() if self.settings.object_inputs == "z_dz" else e + de
        return tuple(self.layer.features(x, x0))

    def network_features(self, meas: Measurement, ref: Reference) -> tuple[np.ndarray, np.ndarray]:
        """Copies of the features of :attr:`networks`, in order, at one measurement and reference."""
        e = (ref.z_d - meas.z).tolist()
        de = (ref.dz_d - meas.dz).tolist()
        return tuple(p.copy() for p in self._features(meas, e, de))

    # The state of the stability predictor's linear model (``dualarm.stability``): the networks' outputs
    # at fixed features, for features that hardly change along the motion.
    def linear_state(self, features: tuple[np.ndarray, ...]) -> np.ndarray:
        """``[W^T phi, W_0^T phi_0]`` (9,) at the given features (those of :meth:`network_features`)."""
        return np.concatenate([phi @ net.weights for net, phi in zip(self.networks, features)])

    def set_linear_state(self, state: np.ndarray, features: tuple[np.ndarray, ...]) -> None:
        """Weights ``W = phi d^T / ||phi||^2`` whose outputs at ``features`` are ``state`` (9,)."""
        offset = 0
        for net, phi in zip(self.networks, features):
            m = net.weights.shape[1]
            net.weights = np.asfortranarray(np.outer(phi, state[offset:offset + m]) / float(phi @ phi))
            offset += m

    def _record(self, s: np.ndarray, s_0: np.ndarray, Dhat: np.ndarray, Fz_d: np.ndarray) -> None:
        d = self._diagnostics
        d[0:6] = s.reshape(6)
        d[6:9] = s_0
        d[9:15] = Dhat.reshape(6)
        d[15:18] = Fz_d
        d[18] = self.arm_net.weight_norm()
        d[19] = self.object_net.weight_norm()
