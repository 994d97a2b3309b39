"""The paper's published results, and which of a run's controllers stand for the paper's.

An experiment file is compared with the paper only when it says so (``paper: table1``,
:class:`dualarm.config.PaperSection`). ``table1`` means: the paper's Table 1 (RMSE of x, y,
theta over 0-3 s for FTSMC and NN-FTSMC, and the improvement of NN-FTSMC over FTSMC) and its
Figs. 2-5. The paper's two controllers are matched to the file's by what they are, the type that
implements the paper's law as printed:

- the paper's FTSMC is a controller of type ``ftsmc``;
- the paper's NN-FTSMC is a controller of type ``nn_ftsmc`` (not ``nn_ftsmc_robust``, whose
  adaptation law is not the paper's).

``paper: {table: table1, ftsmc: NAME, nn_ftsmc: NAME}`` names them; a role left out is the file's one
controller of that type, and no controller of that type leaves the role unmatched (no column).
Two controllers of the type, a name that is not a controller, or a controller of another type are
errors, so the report never has to guess.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping

#: The paper's Table 1, RMSE over 0-3 s (m, m, rad), per role.
TABLE1_RMSE = {"ftsmc": {"x": 0.0122, "y": 0.0102, "theta": 0.0564},
               "nn_ftsmc": {"x": 0.003, "y": 0.0042, "theta": 0.0177}}
#: The paper's improvement of NN-FTSMC over FTSMC, % (Table 1's last column).
TABLE1_IMPROVEMENT = {"x": 75.7, "y": 59.01, "theta": 68.62}
#: The paper's name of each role.
ROLE_NAMES = {"ftsmc": "FTSMC", "nn_ftsmc": "NN-FTSMC"}
#: The controller type that implements each role's law.
ROLE_TYPES = {"ftsmc": "ftsmc", "nn_ftsmc": "nn_ftsmc"}
#: The authors' Simulink fixed step, s.
PAPER_PERIOD = 1e-3
#: Tables an experiment file can name in ``paper``.
TABLES = ("table1",)


def match_controllers(named: Mapping[str, str | None],
                      controllers: Iterable[tuple[str, str]]) -> tuple[dict[str, str], list[tuple[str, str, str]]]:
    """Which controller of a run stands for each of the paper's.

    Parameters
    ----------
    named : role ("ftsmc", "nn_ftsmc") -> the controller name the file gives, or None (match by type).
    controllers : (name, type) of every controller of the run, in config order.

    Returns
    -------
    (roles, problems): role -> controller name, for the roles matched (config order of the roles);
    problems as (key, expected, got) triples, e.g. ("nn_ftsmc", "the name of a controller of type ...",
    "\"x\" of type ftsmc"). No problems and no roles is a problem too (the file compares nothing).
    """
    controllers = list(controllers)
    types = dict(controllers)
    roles: dict[str, str] = {}
    problems: list[tuple[str, str, str]] = []
    for role, kind in ROLE_TYPES.items():
        of_kind = [n for n, t in controllers if t == kind]
        name = named.get(role)
        if name is None:
            if len(of_kind) == 1:
                roles[role] = of_kind[0]
            elif len(of_kind) > 1:
                problems.append((role, f"the name of the controller that stands for the paper's {ROLE_NAMES[role]} "
                                       f"(controllers {', '.join(of_kind)} are all of type {kind})", "nothing"))
        elif name not in types:
            problems.append((role, f"the name of a controller of type {kind} ({', '.join(of_kind) or 'none'})",
                             json.dumps(name)))
        elif types[name] != kind:
            problems.append((role, f"the name of a controller of type {kind}, the paper's {ROLE_NAMES[role]} law "
                                   f"({', '.join(of_kind) or 'none in this file'})",
                             f"{json.dumps(name)} of type {types[name]}"))
        else:
            roles[role] = name
    if not roles and not problems:
        problems.append(("", f"a file with a controller of type {' or '.join(ROLE_TYPES.values())} to compare "
                             "with the paper (or paper: null)", "none"))
    return roles, problems
