"""The Trunk's simulated robot: the documented settings of its [plant] table are applied."""

import numpy as np
import pytest

import softservo
from softservo.plant import make_simulated_robot, read_config


def test_trunk_plant_settings_are_read():
    scene = softservo.find_scene("trunk")
    plant, _ = read_config(scene)
    assert plant.law == "corotational"
    assert plant.young_modulus == pytest.approx(1.2 * scene.young_modulus)
    assert plant.poisson_ratio == pytest.approx(scene.poisson_ratio + 0.02)
    assert np.allclose(plant.attach_offset, [0.0, 0.0, 1e-3])
    assert plant.solver["factor_policy"] == "every_iteration"
    assert plant.solver["rtol"] == 1e-5  # the plant default, not the model's


def test_trunk_plant_is_built_with_them():
    robot = make_simulated_robot("trunk")
    settings = robot.plant.robot.workspace.settings
    assert settings.factor_policy == "every_iteration" and settings.rtol == 1e-5
    assert robot.plant.scene.law == "corotational"
    # attachments moved along the trunk: its sagged rest stays beside the model's
    model = softservo.load_scene("trunk")
    offset = robot.truth().effector - model.effector_position()
    assert abs(offset[0]) < 2e-3  # a 1 mm offset across the trunk tipped it 29 mm
    assert 0.0 < offset[1] < 0.02  # 20% stiffer: it sags less
