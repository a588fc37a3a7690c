"""Solver policies: every way of updating the factor reaches the same equilibrium."""

from __future__ import annotations

import numpy as np
import pytest

import softservo
from softservo import _fem
from softservo.solver_settings import FACTOR_POLICIES

POLICIES = list(FACTOR_POLICIES)


def circle(k: int, n: int = 24) -> np.ndarray:
    theta = 2 * np.pi * k / n
    return 1e-3 * np.array(
        [2 + np.cos(theta), 2 + np.sin(theta), 2 - np.cos(theta), 2 - np.sin(theta)]
    )


@pytest.fixture(scope="module")
def diamond(sofa_scene):
    return softservo.load_scene(sofa_scene)


@pytest.mark.shared
@pytest.mark.parametrize("policy", POLICIES)
@pytest.mark.parametrize("predictor", [0, 2])
def test_policies_reach_the_same_equilibrium(diamond, policy, predictor):
    reference = diamond.spawn()
    robot = diamond.spawn()
    robot.workspace.factor_policy = policy
    robot.workspace.predictor_order = predictor
    for k in range(8):
        reference.set_cable_displacement(circle(k))
        robot.set_cable_displacement(circle(k))
        assert robot.stats.residual <= 1e-6
        assert np.abs(robot.effector_position() - reference.effector_position()).max() < 1e-7
        assert np.allclose(robot.cable_tension(), reference.cable_tension(), rtol=1e-4)
    if policy == "background":
        assert robot.workspace.background_swaps > 0
    robot.workspace.factor_policy = "every_iteration"  # stops the worker thread


@pytest.mark.shared
def test_stale_jacobian_stays_close_to_a_fresh_one(diamond):
    robot = diamond.spawn()
    robot.workspace.factor_policy = "reuse"
    for k in range(6):
        robot.set_cable_displacement(circle(k))
    stale = robot.jacobian(fresh=False)
    fresh = robot.jacobian(fresh=True)
    assert np.linalg.norm(stale - fresh) <= 0.01 * np.linalg.norm(fresh)


@pytest.mark.shared
def test_single_linearization_is_one_newton_step_that_converges_when_repeated(diamond):
    robot = diamond.spawn()
    ws = robot.workspace
    robot.set_cable_displacement(circle(0))
    ws.single_linearization = True
    ws.predictor_order = 0
    ws.set_cable_displacement(circle(1))
    assert robot.stats.iterations == 1
    first = robot.stats.residual
    assert 1e-6 < first < 1e-1
    for _ in range(3):
        ws.solve()
    assert robot.stats.residual <= 1e-6 < first


def test_anderson_acceleration_reaches_the_same_equilibrium(box_model):
    cables = [("c", np.array([0.0, 0.005, 0.01]), np.array([[0.04, 0.005, 0.01]]), 0.02)]
    model, _, _ = box_model(
        cells=(8, 2, 2), gravity=(0, 0, -9.81), young_modulus=5e4, cables=cables
    )
    plain, fast = _fem.Workspace(model), _fem.Workspace(model)
    fast.factor_policy = "reuse"
    fast.anderson_depth = 4
    for delta in np.linspace(0.0, 3e-3, 7):
        plain.set_cable_displacement(np.array([delta]))
        fast.set_cable_displacement(np.array([delta]))
        assert np.abs(plain.positions - fast.positions).max() < 1e-8


def test_bad_solver_settings_are_named(box_model):
    ws = _fem.Workspace(box_model()[0])
    with pytest.raises(_fem.InputError, match="unknown factor policy 'sometimes'"):
        ws.factor_policy = "sometimes"
    with pytest.raises(_fem.InputError, match="unknown tangent 'exactish'"):
        ws.tangent = "exactish"
    with pytest.raises(_fem.InputError, match="rtol must be > 0"):
        ws.rtol = 0.0
    with pytest.raises(_fem.InputError, match="predictor_order must be 0, 1 or 2"):
        ws.predictor_order = 3


def test_every_step_refactorises_only_when_a_large_step_stops_contracting():
    robot = softservo.load_scene("diamond")
    robot.workspace.factor_policy = "every_step"
    robot.set_cable_displacement(np.full(4, 1e-3))
    robot.set_cable_displacement(np.full(4, 1.2e-3))  # small step: one factor suffices
    assert robot.stats.factorizations == 1
    robot.set_cable_displacement(np.array([0.012, 0.0012, 0.0012, 0.0012]))  # 10.8 mm
    assert robot.stats.factorizations > 1
    assert robot.stats.residual <= robot.workspace.rtol


@pytest.mark.shared
def test_background_wait_keeps_the_factor_one_equilibrium_old(diamond):
    # J with fresh=False waits for the worker's factor of the previous equilibrium: on the
    # benchmark circle (0.5 mm steps) that keeps J within 1% of a fresh one, where plain
    # background's factor lags several steps (docs/benchmarks.md).
    from softservo.bench import commands, measure_policy

    run = measure_policy(diamond, "background_wait", commands(4, 14), 4)
    assert max(run.j_error) <= 0.01
    assert max(run.residual) <= 1e-6


def test_lagged_factorises_once_per_step_one_update_from_convergence():
    # After the first solve: the first update(s) on the last solve's factor, one fresh factor
    # at the next iterate, converged one update from it, so the solve's factor gives J as a
    # fresh one does (to the last update).
    robot = softservo.load_scene("diamond")
    robot.workspace.factor_policy = "lagged"
    reference = robot.spawn()
    reference.workspace.factor_policy = "every_iteration"
    for k in range(6):
        robot.set_cable_displacement(circle(k))
        reference.set_cable_displacement(circle(k))
        assert robot.stats.residual <= robot.workspace.rtol
        assert np.abs(robot.effector_position() - reference.effector_position()).max() < 1e-7
        assert robot.stats.factor_updates == 1
        if k == 0:  # the settled state's factor is another policy's: Newton
            assert robot.stats.factorizations == robot.stats.iterations
        else:
            assert robot.stats.factorizations == 1 < robot.stats.iterations
        stale = robot.jacobian(fresh=False)
        fresh = reference.jacobian(fresh=True)
        assert np.linalg.norm(stale - fresh) <= 1e-3 * np.linalg.norm(fresh)


def test_lagged_takes_newton_when_the_last_factor_is_not_the_last_solves():
    robot = softservo.load_scene("diamond")
    ws = robot.workspace
    ws.factor_policy = "lagged"
    robot.set_cable_displacement(circle(0))
    robot.set_cable_displacement(circle(1))
    assert robot.stats.factorizations < robot.stats.iterations  # the stale first update
    robot.jacobian(fresh=True)  # a factor of another state...
    ws.positions = robot.node_positions() * 1.0001  # ...and a state set from outside
    robot.set_cable_displacement(circle(2))
    assert robot.stats.factorizations == robot.stats.iterations  # Newton from the start


def test_lagged_reaches_newtons_equilibrium_after_a_large_command_step():
    # A 10.8 mm step: the first update on the last solve's factor leaves a large residual
    # (as plain Newton's does from there); fresh factors from then on converge to the same
    # equilibrium in at most one more iteration than Newton.
    robot = softservo.load_scene("diamond")
    robot.workspace.factor_policy = "lagged"
    reference = robot.spawn()
    reference.workspace.factor_policy = "every_iteration"
    for r in (robot, reference):
        r.set_cable_displacement(np.full(4, 1.2e-3))
        r.set_cable_displacement(np.array([0.012, 0.0012, 0.0012, 0.0012]))
    assert robot.stats.residual <= robot.workspace.rtol
    assert robot.stats.factor_updates == 1
    assert robot.stats.iterations <= reference.stats.iterations + 1
    assert robot.stats.factorizations == robot.stats.iterations - 1  # the residual grew
    assert np.abs(robot.effector_position() - reference.effector_position()).max() < 1e-7


def test_factor_updates_count_from_the_factors_state():
    robot = softservo.load_scene("diamond")
    ws = robot.workspace
    ws.predictor_order = 0
    ws.factor_policy = "every_iteration"
    robot.set_cable_displacement(np.full(4, 1e-3))
    assert robot.stats.factor_updates == 1  # factorised at the last iterate
    ws.factor_policy = "every_step"
    robot.set_cable_displacement(np.full(4, 1.05e-3))  # one factor, modified Newton on it
    assert robot.stats.factorizations == 1
    assert robot.stats.factor_updates == robot.stats.iterations >= 2
    ws.factor_policy = "reuse"
    robot.set_cable_displacement(np.full(4, 1.07e-3))  # on the factor of the last solve
    assert robot.stats.factorizations == 0 and robot.stats.factor_updates == -1
    robot.jacobian(fresh=True)  # factorises the converged state
    robot.set_cable_displacement(np.full(4, 1.07e-3))  # already there: no update
    assert robot.stats.iterations == 0 and robot.stats.factor_updates == 0


def test_lagged_falls_back_to_command_substeps_and_ends_one_update_from_its_factor():
    # Three iterations are too few for the 10.8 mm step: the direct attempt fails, the
    # command sub-steps (each leg's first updates on the last leg's factor) reach it.
    robot = softservo.load_scene("diamond")
    ws = robot.workspace
    ws.factor_policy = "lagged"
    ws.globalization = "off"
    reference = robot.spawn()
    reference.workspace.factor_policy = "every_iteration"
    big = np.array([0.012, 0.0012, 0.0012, 0.0012])
    for r in (robot, reference):
        r.set_cable_displacement(np.full(4, 1.2e-3))
    ws.max_iterations = 3
    robot.set_cable_displacement(big)
    reference.set_cable_displacement(big)
    assert robot.stats.bisections > 0 and robot.stats.residual <= ws.rtol
    assert robot.stats.factor_updates == 1
    assert np.abs(robot.effector_position() - reference.effector_position()).max() < 1e-7
    stale, fresh = robot.jacobian(fresh=False), reference.jacobian(fresh=True)
    assert np.linalg.norm(stale - fresh) <= 1e-3 * np.linalg.norm(fresh)


@pytest.mark.parametrize("policy", ["reuse", "every_step", "lagged"])
def test_a_large_command_change_on_an_old_factor_is_not_left_to_diverge(policy):
    # From 8 mm back to 0 in one solve: the first update on the factor of the pulled state
    # raises the merit; it is taken back and redone on a fresh factor. Going on from the worse
    # iterate took 12-13 factorisations here (and 240 with sub-steps on the emulator's plant).
    robot = softservo.load_scene("diamond")
    robot.workspace.factor_policy = policy
    reference = robot.spawn()
    reference.workspace.factor_policy = "every_iteration"
    target = np.array([-2.53, 7.12, 2.66, -7.87]) * 1e-3
    for s in np.linspace(0.05, 1.0, 20):
        robot.set_cable_displacement(s * target)
    robot.set_cable_displacement(np.zeros(4))
    reference.set_cable_displacement(np.zeros(4))
    assert robot.stats.bisections == 0
    assert robot.stats.factorizations <= 5
    assert robot.stats.residual <= robot.workspace.rtol
    assert np.abs(robot.effector_position() - reference.effector_position()).max() < 1e-7
