"""Sampling the part of the command box within a tension bound, and continuation."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo import _fem
from softservo.errors import SettingError
from softservo.reduction import ReduceOptions
from softservo.reduction.sampling import PULL_BACK_HALVINGS, Continuation, sample_workspace
from softservo.robot import Robot


@pytest.fixture(scope="module")
def finger() -> Robot:
    return Robot(softservo.find_scene("finger"))


def test_a_command_beyond_the_tension_bound_is_pulled_back_to_it(finger):
    finger.reset()
    end = finger.max_displacement.copy()
    finger.set_cable_displacement(end)
    bound = 0.5 * float(finger.cable_tension()[0])
    finger.reset()
    solver = Continuation(finger, end, max_tension=bound)
    kept = solver.reach(end)
    assert kept is not None and 0 < kept[0] < end[0]
    assert finger.cable_tension()[0] <= bound
    np.testing.assert_array_equal(solver.points[-1], kept)
    # The bound lies within 1/64 of the ray beyond the command kept.
    beyond = finger.spawn()
    beyond.set_cable_displacement(kept + end / 2**PULL_BACK_HALVINGS)
    assert beyond.cable_tension()[0] > bound
    # A command within the bound is kept as it is.
    inside = 0.5 * kept
    np.testing.assert_array_equal(solver.reach(inside), inside)


def test_sampling_within_a_tension_bound_keeps_every_snapshot_within_it(finger):
    commands = np.array([[0.0], [0.005], [0.02], [0.01]])
    free = sample_workspace(finger, commands)
    bound = 0.5 * float(free.tensions[:, 0].max())
    snap = sample_workspace(finger, commands, max_tension=bound)
    assert snap.failed == 0 and len(snap.commands) == 4
    assert np.all(snap.tensions[:, 0] <= bound) and np.all(snap.commands <= commands.max())
    # Commands within the bound are the sampled ones; those beyond it all end at the bound.
    within = free.tensions[:, 0] <= bound
    np.testing.assert_array_equal(snap.commands[within], free.commands[within])
    assert np.ptp(snap.commands[~within]) < commands.max() / 2**PULL_BACK_HALVINGS


def test_a_point_that_fails_from_the_last_state_is_solved_from_the_nearest_sample(finger):
    finger.reset()
    solver = Continuation(finger, np.array([0.02]))
    assert solver.solve(np.array([0.004])) and solver.solve(np.array([0.012]))
    real, calls = solver.apply, []

    def fails_once(point: np.ndarray) -> None:
        calls.append(float(point[0]))
        if len(calls) == 1:
            raise _fem.FemError("no equilibrium (the test's)")
        real(point)

    solver.apply = fails_once
    assert solver.solve(np.array([0.006]))
    # Retried from the nearest converged sample (4 mm), not the last one (12 mm).
    assert calls == [0.006, 0.004, 0.006]
    direct = finger.spawn()
    direct.set_cable_displacement(np.array([0.006]))
    np.testing.assert_allclose(finger.effector_position(), direct.effector_position(), atol=1e-8)
    assert len(solver.points) == 3

    def always_fails(point: np.ndarray) -> None:
        raise _fem.FemError("no equilibrium (the test's)")

    solver.apply = always_fails
    assert not solver.solve(np.array([0.008])) and len(solver.points) == 3


@pytest.mark.parametrize("bad", [0.0, -1.0, float("inf"), float("nan")])
def test_a_tension_box_must_be_positive_and_finite(bad):
    with pytest.raises(SettingError, match="max_tension"):
        ReduceOptions(max_tension=bad)
