"""Names of the report's figures, for config validation without importing the plotting libraries.

``dualarm.config`` checks ``outputs.plots`` against :data:`PLOT_NAMES`; ``dualarm.plots`` draws
them. Keeping the names here lets ``dualarm validate``, ``dualarm schema`` and batch workers
that draw nothing skip importing matplotlib.
"""

from __future__ import annotations

#: Plot names accepted in a config's ``outputs.plots`` list, in drawing order.
PLOT_NAMES = ("disturbance", "x", "y", "theta", "object_wrench", "torques", "contact_forces",
              "internal_forces", "estimates", "sliding", "paper_figures")
