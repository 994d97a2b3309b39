"""Errors the plant raises instead of returning numbers it cannot trust."""


class PlantError(ArithmeticError):
    """Base class: the plant cannot compute a state from these inputs."""


class UnreachablePoseError(PlantError):
    """An arm cannot reach the hand pose that the object pose asks of it."""


class SingularPoseError(PlantError):
    """An arm's Jacobian is singular, or too ill-conditioned to trust."""


class NonFiniteError(PlantError):
    """An input or a computed state is NaN or infinite."""
