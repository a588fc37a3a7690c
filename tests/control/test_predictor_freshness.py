"""SimulationPredictor: Ĵ from the solve's factor only where that factor is recent."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

import softservo
from softservo.control import SimulationPredictor
from softservo.control.analytic import AnalyticRobot
from softservo.control.predictor import FreshJacobianModel, ModelRobot


class RecordingModel(AnalyticRobot):
    """A `FreshJacobianModel`: analytic, with FEM-like policy and statistics; records ``fresh``."""

    def __init__(
        self,
        policy: str,
        iterations: int = 1,
        factorizations: int = 1,
        factor_updates: int | None = None,
    ) -> None:
        super().__init__()
        self.factor_policy = policy
        self.stats = SimpleNamespace(iterations=iterations, factorizations=factorizations)
        if factor_updates is not None:
            self.stats.factor_updates = factor_updates
        self.asked: list[bool] = []
        self._depth = 0  # the analytic methods call each other: record outer calls only

    def _record(self, fresh: bool, call):
        if self._depth == 0:
            self.asked.append(fresh)
        self._depth += 1
        try:
            return call()
        finally:
            self._depth -= 1

    def jacobian(self, fresh: bool = True) -> np.ndarray:
        return self._record(fresh, super().jacobian)

    def compliance(self, fresh: bool = True):
        return self._record(fresh, super().compliance)


@pytest.mark.parametrize(
    ("policy", "iterations", "factorizations", "fresh"),
    [
        ("every_iteration", 7, 7, False),
        ("every_step", 1, 1, False),
        ("every_step", 2, 1, True),  # the start state can be far from the converged one
        ("every_step", 5, 2, True),  # refactorised mid-solve: its age is unknown
        ("every_step", 0, 0, True),  # no solve: the factor may be from an older state
        ("reuse", 2, 1, True),
        ("background", 2, 0, True),
    ],
)
def test_default_freshness_follows_policy_and_solve(policy, iterations, factorizations, fresh):
    model = RecordingModel(policy, iterations, factorizations)
    SimulationPredictor(model).state()
    assert model.asked == [fresh, fresh]


@pytest.mark.parametrize(
    ("policy", "factor_updates", "fresh"),
    [
        ("lagged", 1, False),  # factorised at the iterate before the converged one
        ("lagged", -1, True),  # converged on the last solve's factor: older
        ("every_step", 1, False),
        ("every_step", 2, True),
        ("reuse", 0, False),  # the factor is of the converged state itself
        ("reuse", 3, True),
        ("every_iteration", -1, True),
        ("background", 1, True),  # J may take the worker's factor of an older state
    ],
)
def test_the_cores_factor_updates_decide_where_it_reports_them(policy, factor_updates, fresh):
    model = RecordingModel(policy, iterations=2, factorizations=1, factor_updates=factor_updates)
    SimulationPredictor(model).state()
    assert model.asked == [fresh, fresh]


def test_policy_is_read_at_every_step_and_an_explicit_choice_wins():
    model = RecordingModel("every_step", iterations=1)
    pred = SimulationPredictor(model)
    pred.state()
    model.factor_policy = "reuse"
    pred.advance(np.array([0.001, 0.0, 0.0, 0.0]))
    pred.state()
    assert model.asked == [False, False, True, True]
    forced = RecordingModel("reuse")
    SimulationPredictor(forced, fresh_jacobian=False).state()
    assert forced.asked == [False, False]


def test_the_protocols_say_which_models_choose_their_factor():
    assert isinstance(RecordingModel("reuse"), FreshJacobianModel)
    assert isinstance(AnalyticRobot(), ModelRobot)
    assert not isinstance(AnalyticRobot(), FreshJacobianModel)  # always a fresh Ĵ
    robot = softservo.load_scene("diamond")
    assert isinstance(robot, FreshJacobianModel)
    assert robot.factor_policy == robot.workspace.factor_policy


def test_a_model_missing_part_of_the_contract_is_named():
    class Partial:
        n_actuators, n_effector_dofs = 4, 3

        def reset(self):
            pass

    with pytest.raises(ValueError, match="no set_cable_displacement, effector_position"):
        SimulationPredictor(Partial())


@pytest.mark.slow
def test_builtin_diamond_jacobian_stays_within_a_fifth_of_a_percent():
    """On the real model: after the reset and along cable steps, Ĵ vs a fresh J."""
    robot = softservo.load_scene("diamond")
    robot.workspace.factor_policy = "every_step"  # the policy whose own factor is used
    checker = robot.spawn()
    pred = SimulationPredictor(robot)
    worst = 0.0
    steps = [np.zeros(4)] + [np.full(4, 0.0005)] * 6 + [np.array([0.004, 0.0, 0.0, 0.0])]
    for increment in steps:
        pred.advance(increment)
        jac = pred.state().jacobian
        checker.workspace.positions = robot.node_positions()
        checker.set_cable_displacement(pred.command)
        fresh = checker.jacobian(fresh=True)
        worst = max(worst, float(np.linalg.norm(jac - fresh) / np.linalg.norm(fresh)))
    assert worst < 2e-3
