"""The columns every run's timeseries starts with (``dualarm.experiment`` records them, ``dualarm.config`` sizes them)."""

#: Timeseries columns before the controller's own signals: (name, size).
BASE_COLUMNS: tuple[tuple[str, int], ...] = (
    ("t", 1), ("z", 3), ("z_d", 3), ("e", 3), ("dz", 3), ("dz_d", 3), ("ddz", 3), ("q", 6), ("dq", 6),
    ("tau", 6), ("tau_d", 6), ("F", 6), ("Fz", 3), ("F_int", 6), ("condition", 1))
