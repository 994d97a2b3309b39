"""What the arms need: the joint torques with which the run's plant itself follows the path.

``path_torque`` is the plant's inverse dynamics on the path with the least-norm grasp (no squeeze):
``f + J_B^T E^+ (H_z zddot + g_z)``, ``f = H qddot + C qdot + G`` with ``qdot = A zdot``, for the
plant's own (perturbed) parameters. :func:`torque_need` takes its largest joint magnitude along the
path and adds the largest joint magnitude of the disturbance ``tau_d`` (a controller that rejects it
applies about its opposite): the scale, in N m, against which the oscillation check
(:mod:`dualarm.oscillation`) measures a limit cycle's amplitude and calls a torque physically absurd.

For the authors' point-contact grasp (``plant.grasp: point_contact``) the rigid grasp's inverse dynamics of
the same parameters stands in: the point contact's least-norm contact forces ``E^+`` are singular with
the hands at their grasp points (``E E^T`` of condition 1e17 at the paper's start pose), so its own
inverse dynamics gives no usable scale; the two plants carry the same arms and object, and the rigid
grasp's need (about 32 N m on the paper's path against a point-contact run's 37-150 N m after its start)
is the torque scale of the task.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dualarm_plant import ClosedChain, PlantConfig

from .trajectory import QuinticPath

#: Instants per path segment at which the inverse dynamics is evaluated (a quintic segment's torque is
#: smooth: its peak between samples 1/64 of the segment apart is within ~0.1 % of the sampled one).
SAMPLES_PER_SEGMENT = 64


def path_torque(chain: ClosedChain, z: np.ndarray, dz: np.ndarray, ddz: np.ndarray) -> np.ndarray:
    """The torque (6,), N m, with which the plant of ``chain`` follows the pose z, velocity dz and
    acceleration ddz (3,) each: its inverse dynamics with the least-norm contact wrenches."""
    terms = chain.terms(z, dz)
    return (chain.reference_torques(terms, dz, ddz) + chain.contact_torques(terms, chain.body.wrench(ddz))).reshape(6)


@dataclass(frozen=True)
class TorqueNeed:
    """The torque scale of a run, N m.

    Attributes
    ----------
    path : largest |joint torque| of the plant's inverse dynamics along the path (over the run's duration)
    disturbance : largest |tau_d| over the run's grid
    """

    path: float
    disturbance: float

    @property
    def total(self) -> float:
        """``path + disturbance``, N m."""
        return self.path + self.disturbance

    def describe(self) -> str:
        """``"48.8 N m (path 30.1 + disturbance 18.7)"``."""
        return f"{self.total:.3g} N m (path {self.path:.3g} + disturbance {self.disturbance:.3g})"


def torque_need(plant: PlantConfig, path: QuinticPath, duration: float, tau_d: np.ndarray) -> TorqueNeed:
    """The :class:`TorqueNeed` of a run: its ``plant`` (perturbed parameters, initial state), its ``path``, the
    run's ``duration`` (s) and disturbance samples ``tau_d`` (K, 6), N m."""
    starts = np.concatenate([[0.0], np.cumsum(path.settings.durations)])
    end = min(duration, float(starts[-1]))
    times = np.unique(np.concatenate([np.linspace(a, b, SAMPLES_PER_SEGMENT + 1) for a, b in zip(starts[:-1], starts[1:])]))
    times = np.append(times[times < end], end)
    z, dz, ddz = path.evaluate(times)
    chain = ClosedChain(plant.params)          # the rigid grasp's, for the point contact too (module docstring)
    peak = max(float(np.max(np.abs(path_torque(chain, z[i], dz[i], ddz[i])))) for i in range(len(times)))
    disturbance = float(np.max(np.abs(tau_d))) if len(tau_d) else 0.0
    return TorqueNeed(path=peak, disturbance=disturbance)
