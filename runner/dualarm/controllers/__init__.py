"""Controllers of the dual-arm object: FTSMC, FTSMC with integral action, NN-FTSMC (the paper's and a robust variant), a computed-torque baseline, and the interface.

``CONTROLLERS`` maps the names used in experiment files to classes; ``controller_class`` also
loads a user's class from ``"package.module:ClassName"``.
"""

from .base import CONTROLLERS, Controller, ControllerSettings, Measurement, Reference, controller_class, register
from .computed_torque import ComputedTorque, ComputedTorqueSettings
from .ftsmc import FTSMC, FTSMCSettings
from .ftsmc_integral import FTSMCIntegral, FTSMCIntegralSettings
from .nn_ftsmc import NNFTSMC, NNFTSMCSettings, NetworksSettings
from .nn_ftsmc_robust import NNFTSMCRobust, NNFTSMCRobustSettings
from .rbf import RBFLayer, RBFNetwork, RBFSettings

__all__ = [
    "CONTROLLERS", "ComputedTorque", "ComputedTorqueSettings", "Controller", "ControllerSettings", "FTSMC",
    "FTSMCIntegral", "FTSMCIntegralSettings", "FTSMCSettings", "Measurement", "NNFTSMC", "NNFTSMCRobust",
    "NNFTSMCRobustSettings", "NNFTSMCSettings", "NetworksSettings", "RBFLayer", "RBFNetwork", "RBFSettings",
    "Reference", "controller_class", "register",
]
