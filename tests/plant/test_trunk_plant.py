"""The Trunk's simulated robot: no [plant] table, the documented defaults, settled and stepped."""

import re
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo.builtin import builtin_scene_path
from softservo.plant import PlantSettleError, make_simulated_robot, read_config
from softservo.plant.config import (
    DEFAULT_ATTACH_SHIFT,
    DEFAULT_LAW,
    DEFAULT_MODULUS_RATIO,
    DEFAULT_PLANT_SOLVER,
    DEFAULT_POISSON_SHIFT,
)
from softservo.plant.fem_plant import SETTLE_FACTOR_POLICY, SETTLE_LOAD_STEPS


@pytest.fixture(scope="module")
def trunk_without_plant(tmp_path_factory) -> Path:
    """The built-in Trunk's scene file with any [plant] table cut out, beside its mesh."""
    source = builtin_scene_path("trunk")
    text = source.read_text()
    # a [plant] table (and its sub-tables) runs up to the next table that is not one of them
    text = re.sub(r"(?ms)^\[plant(\.[a-z_]+)?\]\n.*?(?=^\[(?!plant))", "", text)
    assert not re.search(r"(?m)^\[plant", text)
    text = text.replace('file = "trunk.vtu"', f'file = "{source.parent / "trunk.vtu"}"')
    path = tmp_path_factory.mktemp("trunk") / "trunk_no_plant.toml"
    path.write_text(text)
    return path


def test_the_trunk_has_no_plant_table():
    assert softservo.find_scene("trunk").plant == {}


def test_a_scene_without_plant_gets_the_documented_defaults(trunk_without_plant):
    scene = softservo.read_scene(trunk_without_plant)
    plant, _ = read_config(scene)
    assert plant.mesh is None and plant.law == DEFAULT_LAW == "neohookean"
    assert plant.young_modulus == pytest.approx(DEFAULT_MODULUS_RATIO * scene.young_modulus)
    assert plant.poisson_ratio == pytest.approx(scene.poisson_ratio + DEFAULT_POISSON_SHIFT)
    assert plant.attach_offset is None  # along each cable
    assert dict(plant.solver) == DEFAULT_PLANT_SOLVER == {"rtol": 1e-5}


def test_a_scene_without_plant_settles_and_steps(trunk_without_plant):
    scene = softservo.read_scene(trunk_without_plant)
    robot = make_simulated_robot(scene, overrides={"sensor": {"noise": 0.0}})
    fem = robot.plant.robot
    # the step policy is the model scene's (Newton on the Trunk), rtol the plant default's
    settings = fem.workspace.settings
    assert settings.factor_policy == scene.solver["factor_policy"] == "every_iteration"
    assert settings.rtol == 1e-5
    assert robot.plant.scene.law == "neohookean"
    # Newton at full gravity at once diverges on the Neo-Hookean Trunk: the load steps settle it
    assert fem.settle_steps == len(SETTLE_LOAD_STEPS)
    assert fem.workspace.stats.residual <= 1e-5
    assert fem.settles == 1  # building it reset it three times, but settled it once
    # every attachment 1 mm towards its pull point: along the trunk (-z), not across it
    for model_cable, plant_cable in zip(scene.cables, robot.plant.scene.cables, strict=True):
        shift = np.asarray(plant_cable.attach) - np.asarray(model_cable.attach)
        assert np.allclose(np.linalg.norm(shift, axis=1), DEFAULT_ATTACH_SHIFT, rtol=1e-12)
        assert np.allclose(shift, [0.0, 0.0, -DEFAULT_ATTACH_SHIFT], atol=5e-6)
    model = softservo.Robot(scene)
    offset = robot.truth().effector - model.effector_position()
    assert abs(offset[0]) < 2e-3  # an offset across the trunk tipped its rest 27 mm sideways
    assert 0.005 < offset[1] < 0.025  # 20% stiffer: it sags less (15.5 of the model's ~50 mm)
    # it steps: the cables at rest, all pulled 0.5 mm, then one long cable 0.5 mm more
    commands = [np.zeros(8), np.full(8, 5e-4), np.r_[5e-4, 1e-3, np.full(6, 5e-4)]]
    tips = []
    for command in commands:
        robot.send(command)
        tips.append(robot.truth().effector)
        assert fem.workspace.stats.iterations <= 10 and fem.workspace.stats.bisections == 0
        assert np.all(robot.truth().cable_tension >= 0.0)
    assert np.all(np.isfinite(tips)) and robot.truth().step == 3
    assert np.linalg.norm(tips[2] - tips[0]) > 1e-4  # the pulls moved the tip
    robot.reset()  # after steps a reset settles again, to the same rest
    assert fem.settles == 2 and np.allclose(
        robot.truth().effector, model.effector_position() + offset
    )


def test_the_settle_restores_the_step_policy():
    # a plant whose step policy is not Newton's: the settle's own policy does not stay
    robot = make_simulated_robot("finger", overrides={"plant": {"factor_policy": "reuse"}})
    assert SETTLE_FACTOR_POLICY == "every_iteration"
    assert robot.plant.robot.workspace.settings.factor_policy == "reuse"
    assert robot.plant.robot.settle_steps == 1  # the Finger settles at once
    robot.send(np.array([1e-3]))
    assert robot.plant.robot.workspace.settings.factor_policy == "reuse"


def test_a_plant_that_cannot_hold_itself_is_a_clear_error():
    soft = {"young_modulus": 300.0, "max_bisections": 1, "globalization": "off"}
    with pytest.raises(PlantSettleError) as err:
        make_simulated_robot("finger", overrides={"plant": soft})
    message = str(err.value)
    assert "finger.toml" in message and "no equilibrium at rest under gravity" in message
    assert "neohookean law, E = 300 Pa" in message and "[plant] law" in message
    assert isinstance(err.value, softservo.FemError)  # the CLI reports it as the core's
