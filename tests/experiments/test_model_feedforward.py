"""Controller 2's robot-increment feed-forward keeps the model on the robot (Diamond circle)."""

import pytest

from softservo.control import ControllerConfig
from softservo.experiments import ExperimentSpec, run_experiment

#: The plant on the model's coarse mesh (fast; it still differs from the model).
COARSE = {"plant": {"mesh": "diamond.vtu"}}


@pytest.mark.slow
@pytest.mark.parametrize("feedforward, bound", [("robot-increment", 0.5), ("none", None)])
def test_model_minus_robot_on_a_short_switched_run(tmp_path, feedforward, bound):
    spec = ExperimentSpec(
        controller="switched",
        steps=75,
        loss=((60, 68),),
        config=ControllerConfig(model_feedforward=feedforward),
        plant_overrides=COARSE,
    )
    result = run_experiment(spec, "diamond", tmp_path / feedforward, progress=False, plots=False)
    assert not result.error
    gap = result.summary["model_mean_error_mm"]
    if bound is not None:
        assert gap <= bound
    else:
        # the paper's law drops y_{k+1} - y_k: the model lags the robot on the circle by
        # about v / kps (0.49 mm per step / 0.5), which the bound above would catch
        assert gap > 0.5
