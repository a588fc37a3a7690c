"""The real servo loop (controller + predictor + plant with latency) against the exact analysis."""

import numpy as np
import pytest

from softservo.control import (
    AnalyticPlant,
    ClosedLoopController,
    ControllerConfig,
    Line,
    ServoLoop,
    analyse,
)


@pytest.mark.parametrize("latency", [0, 1, 2])
def test_loop_converges_inside_and_diverges_outside_the_exact_bound(linear_robot, latency):
    model = linear_robot()
    plant_robot = linear_robot(rotation_deg=30.0, lateral=1.3)
    report = analyse(plant_robot.jacobian(), model.jacobian(), latency=latency)
    rest = model.effector_position()
    target = Line(rest + np.array([1e-3, 0.0, -1e-3]), rest + np.array([1e-3, 0.0, -1e-3]), 1)
    start = np.linalg.norm(plant_robot.effector_position() - target(0))
    errors = {}
    for name, factor in (("inside", 0.95), ("outside", 1.05)):
        plant = AnalyticPlant(linear_robot(rotation_deg=30.0, lateral=1.3), latency=latency)
        cfg = ControllerConfig(kp=factor * report.kp_max_exact)
        loop = ServoLoop(plant, ClosedLoopController(linear_robot(), cfg), target)
        seen = [
            np.linalg.norm(plant.truth().effector - target(0)) / start for _ in loop.steps(1500)
        ]
        errors[name] = (seen[-1], max(seen))
    assert errors["inside"][0] < 1e-3 and errors["inside"][1] < 2.0
    # (the analytic robot saturates at metres of cable, so look at the largest error)
    assert errors["outside"][1] > 1e3


def test_one_step_of_latency_halves_the_gain_the_loop_tolerates(linear_robot):
    # The same loop, kp = 1.5: fine without delay, divergent with one step (limit 1.0).
    def final_error(latency):
        plant = AnalyticPlant(linear_robot(), latency=latency)
        rest = plant.truth().effector
        target = Line(rest + np.array([1e-3, 0.0, 0.0]), rest + np.array([1e-3, 0.0, 0.0]), 1)
        loop = ServoLoop(
            plant, ClosedLoopController(linear_robot(), ControllerConfig(kp=1.5)), target
        )
        loop.run(300)
        return np.linalg.norm(plant.truth().effector - target(0))

    assert final_error(0) < 1e-12
    assert final_error(1) > 1.0
