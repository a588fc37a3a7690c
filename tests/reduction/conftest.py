"""A small reduced model of the built-in Diamond, built once per test session."""

from __future__ import annotations

from pathlib import Path

import pytest

import softservo
from softservo.reduction import ReduceOptions, reduce_scene

#: Few samples and modes keep the offline cost small (a few seconds on the built-in Diamond).
TEST_OPTIONS = ReduceOptions(samples=24, modes=24, ecsw_tol=5e-3, seed=0)


@pytest.fixture(scope="session")
def diamond_scene() -> softservo.Scene:
    return softservo.find_scene("diamond")


@pytest.fixture(scope="session")
def diamond_basis_file(diamond_scene, tmp_path_factory) -> Path:
    """The reduced model of the built-in Diamond, saved to a file."""
    basis = reduce_scene(diamond_scene, TEST_OPTIONS)
    return basis.save(tmp_path_factory.mktemp("reduced") / "diamond.npz")
