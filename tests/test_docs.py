"""The project's documentation (docs/): the tests it names exist, it names no file outside the repository,
and the facts it states that no other test holds."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import numpy as np

from dualarm.trajectory import QuinticPath
from dualarm_plant import ClosedChain, PlantParams

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted((ROOT / "docs").glob("*.md"))


def _tests_in(path: Path) -> set[str]:
    return {node.name for node in ast.walk(ast.parse(path.read_text())) if isinstance(node, ast.FunctionDef)}


def test_every_test_the_docs_name_exists():
    named = [(doc.name, f, t) for doc in DOCS for f, t in re.findall(r"(test_\w+\.py)::(test_\w+)", doc.read_text())]
    assert len(named) > 30, named
    missing = [n for n in named
               if not (ROOT / "tests" / n[1]).is_file() or n[2] not in _tests_in(ROOT / "tests" / n[1])]
    assert not missing, f"docs name tests that do not exist: {missing}"


def test_docs_and_readmes_name_no_file_outside_the_repository():
    for path in [*DOCS, ROOT / "README.md", ROOT / "fmu" / "README.md"]:
        text = path.read_text()
        assert not re.search(r"shared/design|\.\./paper|\.\./shared", text), \
            f"{path.name} names a file outside the repository"
        for doc in re.findall(r"`(docs/[\w.-]+\.md)`", text):
            assert (ROOT / doc).is_file(), f"{path.name} cites missing {doc}"


def test_default_geometry_stays_clear_of_singular_poses_along_the_path():
    """docs/math.md: along the paper's path min |det J_i| = 0.76 and 0.79, and q(0) from inverse kinematics."""
    chain = ClosedChain(PlantParams())
    z, _, _ = QuinticPath().evaluate(np.linspace(0.0, 2.0592, 400))
    dets = np.array([[abs(np.linalg.det(j)) for j in chain.terms(zk, np.zeros(3)).J] for zk in z])
    np.testing.assert_allclose(dets.min(axis=0), [0.76, 0.79], atol=0.005, err_msg="min |det J_i| along the path")
    q0 = chain.configuration(np.array([0.54, 1.4, 0.0])).reshape(6)
    np.testing.assert_allclose(q0, [2.5479, -1.8785, -0.0585, 1.7539, 1.5927, -2.0376], rtol=0, atol=5e-5,
                               err_msg="q(0) as docs/math.md prints it (4 decimals)")
