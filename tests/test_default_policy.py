"""The factor policy a scene gets: its own, or the default whose Ĵ stays within 1%."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo.bench import J_ERROR_BOUND, commands, measure_policy
from softservo.cli.bench import exact_jacobian_step
from softservo.solver_settings import DEFAULT_FACTOR_POLICY, factor_policy_choice


def test_the_builtin_diamond_sets_its_own_policy():
    robot = softservo.load_scene("diamond")
    policy, reason = factor_policy_choice(robot.scene.solver)
    assert policy == robot.workspace.factor_policy == "reuse"
    assert "set by the scene" in reason


def test_the_default_is_the_lagged_newton():
    # Measured fastest under the exact-Ĵ rule on SOFA's Diamond (docs/benchmarks.md).
    assert DEFAULT_FACTOR_POLICY == "lagged"


@pytest.mark.shared
def test_sofas_diamond_has_no_solver_table_and_gets_the_default(sofa_scene):
    robot = softservo.load_scene(sofa_scene)
    assert robot.scene.solver == {}
    policy, reason = factor_policy_choice(robot.scene.solver)
    assert policy == robot.workspace.factor_policy == DEFAULT_FACTOR_POLICY
    assert "default" in reason and "exact-Ĵ" in reason


@pytest.mark.shared
def test_the_default_policy_keeps_j_within_one_percent_in_the_loop(sofa_scene):
    # The controllers' step (the predictor's exact-Ĵ rule) on SOFA's Diamond, as it loads.
    robot = softservo.load_scene(sofa_scene)
    cmds = commands(robot.n_actuators, 12)
    policy = robot.workspace.factor_policy
    run = measure_policy(robot, policy, cmds, 4, model_step=exact_jacobian_step)
    assert max(run.j_error) <= J_ERROR_BOUND
    # Ĵ from the solve's own factor: one factorisation per step, none of its own for Ĵ.
    assert np.mean(run.factorizations) <= 1.25
    assert max(run.factorizations) <= 2
