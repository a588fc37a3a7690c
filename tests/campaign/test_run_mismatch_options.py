"""``softservo run``'s mismatch and noise options reach the simulated robot's tables."""

import numpy as np
import pytest

import softservo
from softservo.cli import build_parser
from softservo.cli.run import spec_from_args
from softservo.plant.config_read import read_config


def test_options_become_the_plants_overrides():
    scene = softservo.find_scene("diamond")
    args = build_parser().parse_args(
        ["run", "diamond", "--modulus-scale", "1.5", "--attach-offset", "0,2,0", "--noise", "0.3",
         "--latency", "2"]
    )  # fmt: skip
    spec = spec_from_args(args, scene)
    plant, sensor = read_config(scene, spec.plant_overrides)
    assert plant.young_modulus == pytest.approx(1.5 * scene.young_modulus)
    np.testing.assert_allclose(plant.attach_offset, [0.0, 2e-3, 0.0])
    assert sensor.noise == pytest.approx(0.3e-3)
    assert sensor.latency == 2
    # without them the scene's tables stand
    default = spec_from_args(build_parser().parse_args(["run", "diamond"]), scene)
    assert default.plant_overrides == {}


@pytest.mark.parametrize(
    ("option", "value", "reason"),
    [
        ("--modulus-scale", "0", "argument --modulus-scale: must be a finite number > 0, got 0"),
        ("--attach-offset", "1,0", "argument --attach-offset: expected X,Y,Z in mm"),
        ("--attach-offset", "1,nan,0", "argument --attach-offset: expected X,Y,Z in mm"),
        ("--noise", "-0.1", "argument --noise: must be a finite number >= 0, got -0.1"),
    ],
)
def test_bad_values_are_one_line(capsys, option, value, reason):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["run", "diamond", option, value])
    assert exc.value.code == 2
    assert reason in capsys.readouterr().err.strip().splitlines()[-1]
