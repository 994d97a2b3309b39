"""Physics of two planar 3-DOF arms carrying one object, by rigid grasps or point contacts (numpy only).

Importable without pythonfmu or fmpy: the FMU wraps :class:`Plant`, and the controllers reuse
:class:`ClosedChain` (or :class:`PointContactChain`) and :class:`PlanarArms` with nominal parameters.
"""

from .arm import PlanarArms
from .closed_chain import ChainTerms, ClosedChain
from .errors import NonFiniteError, PlantError, SingularPoseError, UnreachablePoseError
from .grasp import Grasp, grasp_matrix, grasp_pseudoinverse, internal_wrench, point_maps
from .plant import Plant, PlantOutputs, PlantState
from .point_contact import ContactState, PointContactChain
from .params import InitialState, IntegratorSettings, PlantConfig, PlantParams
from .rigid_object import RigidObject

__all__ = [
    "ChainTerms", "ClosedChain", "ContactState", "Grasp", "InitialState", "IntegratorSettings", "NonFiniteError",
    "PlanarArms", "Plant", "PlantConfig", "PlantOutputs", "PlantState", "PlantError", "PlantParams",
    "PointContactChain", "RigidObject", "SingularPoseError",
    "UnreachablePoseError", "grasp_matrix", "grasp_pseudoinverse", "internal_wrench", "point_maps",
]
