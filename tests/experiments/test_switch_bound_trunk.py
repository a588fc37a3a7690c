"""The Trunk, whose model is millimetres off in open loop, switches without a jump by default."""

import pytest

from softservo.control import ControllerConfig
from softservo.experiments import ExperimentSpec, TrajectorySpec, run_experiment


def _switched(tmp_path, **config):
    spec = ExperimentSpec(
        controller="switched",
        steps=75,
        loss=((45, 55),),
        config=ControllerConfig(model_feedforward="robot-increment", **config),
        trajectory=TrajectorySpec(approach_steps=10),  # the scene's 5 mm circle, 191 steps
        settle_steps=15,
    )
    result = run_experiment(spec, "trunk", tmp_path / str(config), progress=False, plots=False)
    assert not result.error, result.error
    return result.summary


@pytest.mark.slow
def test_trunk_switches_within_the_path_step(tmp_path):
    s = _switched(tmp_path)
    assert [w["event"] for w in s["switches"]] == ["lost", "regained"]
    # the path's step is 0.16 mm a period; the model's Ĵ predicts the robot's motion roughly
    assert s["max_switch_jump_mm"] < 0.4
    # eq. (25) and the fade-in alone: half the 5-6 mm open-loop drift in one period at p = 0.5
    assert _switched(tmp_path, switch_bound=False)["max_switch_jump_mm"] > 1.0
