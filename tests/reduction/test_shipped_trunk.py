"""The Trunk's shipped reduced basis: built from its scene, matching it, near the full model."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo.reduction import load_basis, load_reduced
from softservo.reduction.shipped import SHIPPED_OPTIONS, match_basis, shipped_basis_path
from softservo.robot import Robot

#: The reduced Trunk's effector against the full one where a run goes (docs/reduction.md, "The
#: Trunk": 0.48 mm median, 1.34 mm max along the default closed-loop run's commands, 1.48 mm
#: at the settled trunk with its slack taken up).
EFFECTOR_TOL_M = 2e-3
#: Commands (mm) around the settled trunk with every cable just taut, where a run starts.
TAUT_MM = np.array([0.0, 2.49, 5.57, 2.88, 0.0, 1.56, 3.67, 1.73])
OFFSETS_MM = np.array(
    [
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [2.0, 0.5, 0.0, 1.0, 0.0, 0.3, 0.0, 0.2],
        [0.5, 1.5, 0.0, 0.0, 0.0, 0.8, 0.5, 0.0],
    ]
)


@pytest.fixture(scope="module")
def trunk() -> softservo.Scene:
    return softservo.find_scene("trunk")


def test_the_trunk_ships_a_basis_of_its_scene_sampled_within_its_tension_bound(trunk):
    path = shipped_basis_path("trunk")
    assert path is not None and path.stat().st_size < 3e6
    match = match_basis(trunk, path)
    assert match.matches, match.differs
    basis = load_basis(path)
    options = SHIPPED_OPTIONS["trunk"]
    assert basis.info["max_tension"] == options["max_tension"]
    assert basis.info["samples"] + basis.info["samples_failed"] == options["samples"]
    assert basis.info["samples_failed"] <= 0.1 * options["samples"]
    limits = Robot(trunk).max_displacement
    assert np.all(basis.train_commands >= 0) and np.all(basis.train_commands <= limits)


def test_the_reduced_trunk_follows_the_full_one_where_a_run_goes(trunk):
    full, reduced = Robot(trunk), load_reduced(trunk, shipped_basis_path("trunk"))
    errors = []
    for offset in OFFSETS_MM:
        cmd = (TAUT_MM + offset) * 1e-3
        full.set_cable_displacement(cmd)
        reduced.set_cable_displacement(cmd)
        errors.append(np.linalg.norm(reduced.effector_position() - full.effector_position()))
        np.testing.assert_allclose(reduced.cable_tension(), full.cable_tension(), atol=0.15)
    print("effector errors (mm):", np.round(np.array(errors) * 1e3, 3))
    assert max(errors) < EFFECTOR_TOL_M
