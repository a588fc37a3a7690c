"""[plant] and [sensor] tables: defaults documented and equal to the code's, errors located."""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo import SceneError
from softservo.plant import (
    ActuatorConfig,
    BurstConfig,
    CameraConfig,
    SensorConfig,
    camera_config,
    config_read,
    make_simulated_robot,
    read_config,
)

DOCS = Path(__file__).resolve().parents[2] / "docs" / "plant.md"


def test_builtin_tables_are_the_documented_defaults(diamond):
    plant, sensor = read_config(diamond)
    assert plant.mesh.name == "diamond_fine.vtu"
    assert (plant.law, plant.young_modulus, plant.poisson_ratio) == ("neohookean", 216e3, 0.47)
    assert np.allclose(plant.attach_offset, [1e-3, 0.0, 0.0])
    assert plant.actuator == ActuatorConfig()  # the table states the code's defaults
    assert plant.actuator.spool_radius == 0.010 and plant.actuator.ticks_per_turn == 4096
    assert plant.loads == ()
    camera = replace(sensor.camera, target=None)
    assert replace(sensor, camera=camera) == SensorConfig()
    assert sensor.noise == pytest.approx(1e-4) and sensor.latency == 0
    assert sensor.bursts == BurstConfig() and sensor.camera == CameraConfig()


def test_every_key_is_documented():
    text = DOCS.read_text()
    keys = (
        config_read.PLANT_KEYS + config_read.ACTUATOR_KEYS + config_read.LOAD_KEYS
        + config_read.SENSOR_KEYS + config_read.BURST_KEYS + camera_config.CAMERA_KEYS
    )  # fmt: skip
    missing = [k for k in keys if f"`{k}`" not in text]
    assert not missing, f"docs/plant.md does not document {missing}"


def test_scene_without_tables_gets_relative_defaults(scene_variant):
    scene = softservo.read_scene(scene_variant(""))
    plant, sensor = read_config(scene)
    assert plant.mesh is None  # the model's own mesh
    assert plant.young_modulus == pytest.approx(1.2 * scene.young_modulus)
    assert plant.poisson_ratio == pytest.approx(scene.poisson_ratio + 0.02)
    assert sensor == SensorConfig()


def test_lengths_follow_the_length_unit(scene_variant):
    extra = """
[plant]
attach_offset = [0.0, 2.0, 0.0]
[plant.actuator]
spool_radius = 5.0
max_speed = inf
backlash = 0.1
position_max = 15.0
[[plant.load]]
force = [0.0, 0.0, -0.5]
start = 1.0
stop = 2.0
[sensor]
noise = 0.05
outlier_magnitude = 2.0
"""
    plant, sensor = read_config(softservo.read_scene(scene_variant(extra)))
    assert np.allclose(plant.attach_offset, [0.0, 2e-3, 0.0])
    a = plant.actuator
    assert (a.spool_radius, a.max_speed, a.backlash, a.position_max) == pytest.approx(
        (5e-3, np.inf, 1e-4, 0.015)
    )
    assert a.tick == pytest.approx(2 * np.pi * 5e-3 / 4096)
    (load,) = plant.loads
    assert load.point is None and (load.start, load.stop) == (1.0, 2.0)
    assert sensor.noise == pytest.approx(5e-5) and sensor.outlier_magnitude == pytest.approx(2e-3)


def test_overrides_replace_key_by_key(diamond):
    plant, sensor = read_config(
        diamond,
        {"plant": {"young_modulus": 2e5, "actuator": {"backlash": 0.0}},
         "sensor": {"latency": 2, "bursts": {"enter": 0.1}}},
    )  # fmt: skip
    assert plant.young_modulus == 2e5 and plant.poisson_ratio == 0.47
    assert plant.actuator.backlash == 0.0 and plant.actuator.ticks_per_turn == 4096
    assert sensor.latency == 2 and sensor.noise == pytest.approx(1e-4)
    assert sensor.bursts.enter == 0.1 and sensor.bursts.exit == 0.25


def line_of(path: Path, text: str) -> int:
    """The last line holding ``text`` (the appended tables come last)."""
    lines = path.read_text().splitlines()
    return max(i for i, line in enumerate(lines, 1) if text in line)


@pytest.mark.parametrize(
    ("extra", "bad_line", "words"),
    [
        (
            "[plant]\nyoung_modulous = 2e5\n",
            "young_modulous",
            ["unknown key", "[plant] young_modulous"],
        ),
        (
            "[plant.actuator]\nspool_radus = 5.0\n",
            "spool_radus",
            ["unknown key", "[plant.actuator] spool_radus"],
        ),
        (
            "[[plant.load]]\nforce = [0.0, 0.0, -1.0]\nstrat = 1.0\n",
            "strat",
            ["[plant.load] #0 strat"],
        ),
        ("[sensor]\nnoize = 0.1\n", "noize", ["unknown key", "[sensor] noize"]),
        ("[sensor.bursts]\nenter = 0.1\nexits = 0.2\n", "exits", ["[sensor.bursts] exits"]),
        ("[sensor.camera]\ncameras = 3\n", "cameras", ["[sensor.camera] cameras"]),
        ('[plant]\nlaw = "hookean"\n', "law", ["[plant] law", "'neohookean'"]),
        ("[plant]\nyoung_modulus = -5.0\n", "young_modulus", ["[plant] young_modulus", "> 0"]),
        ("[plant]\npoisson_ratio = 0.5\n", "poisson_ratio", ["poisson_ratio", "(-1, 0.5)"]),
        ("[plant]\nattach_offset = [1.0, 0.0]\n", "attach_offset", ["attach_offset", "3 numbers"]),
        ('[plant]\nfactor_policy = "sometimes"\n', "factor_policy", ["factor_policy"]),
        ("[plant]\npredictor_order = 3\n", "predictor_order", ["predictor_order", "0, 1 or 2"]),
        (
            "[plant.actuator]\nticks_per_turn = 40.5\n",
            "ticks_per_turn",
            ["ticks_per_turn", "integer"],
        ),
        ("[plant.actuator]\ntime_constant = -0.1\n", "time_constant", ["time_constant", ">= 0"]),
        ("[plant.actuator]\nmax_speed = 0.0\n", "max_speed", ["max_speed", "> 0"]),
        (
            "[plant.actuator]\nposition_min = 5.0\nposition_max = 2.0\n",
            "position_max",
            ["position_min", "below"],
        ),
        (
            "[[plant.load]]\nforce = [0.0, 0.0, -1.0]\nstart = 2.0\nstop = 1.0\n",
            "stop",
            ["stop", "after start"],
        ),
        (
            "[[plant.load]]\nforce = [0.0, 0.0, -1.0]\nstop = 1.0\nramp = 0.8\n",
            "ramp",
            ["ramp", "twice"],
        ),
        ("[[plant.load]]\nstart = 1.0\n", "[[plant.load]]", ["missing key", "force"]),
        ('[sensor]\nkind = "lidar"\n', "kind", ["[sensor] kind", "'camera'"]),
        ("[sensor]\nnoise = -0.1\n", "noise", ["[sensor] noise", ">= 0"]),
        ("[sensor]\nlatency = -1\n", "latency", ["[sensor] latency", ">= 0"]),
        ("[sensor]\nrate = inf\n", "rate", ["[sensor] rate", "finite"]),
        ("[sensor]\nnoise = inf\n", "noise", ["[sensor] noise", "finite"]),
        ("[plant.actuator]\nbacklash = inf\n", "backlash", ["backlash", "finite"]),
        (
            "[[plant.load]]\nforce = [0.0, 0.0, -1.0]\nramp = inf\n",
            "ramp",
            ["[plant.load] #0 ramp", "finite"],
        ),
        ("[sensor.camera]\nazimuth0_deg = inf\n", "azimuth0_deg", ["azimuth0_deg", "finite"]),
        ("[sensor]\ndropouts = [[5, 3]]\n", "dropouts", ["[sensor] dropouts", "[5, 3]"]),
        ('[sensor]\ndropouts = [[5, "x"]]\n', "dropouts", ["[sensor] dropouts", "pair"]),
        (
            "[sensor]\noutlier_probability = 1.5\n",
            "outlier_probability",
            ["outlier_probability", "[0, 1]"],
        ),
        (
            "[sensor.bursts]\nenter = 0.1\nexit = 0.0\n",
            "exit",
            ["[sensor.bursts] exit", "must end"],
        ),
        ("[sensor.camera]\nn_cameras = 1\n", "n_cameras", ["n_cameras", ">= 2"]),
        ("[sensor.camera]\nimage_size = [640.5, 480]\n", "image_size", ["image_size"]),
        ("[sensor.camera]\noccluders = [{center = [0.0, 0.0]}]\n", "occluders", ["occluders"]),
        ("[sensor]\ncamera = 3\n", "camera = 3", ["[sensor.camera] must be a table"]),
    ],
)
def test_bad_tables_name_file_line_and_key(scene_variant, extra, bad_line, words):
    path = scene_variant(extra)
    scene = softservo.read_scene(path)
    with pytest.raises(SceneError) as err:
        read_config(scene)
    message = str(err.value)
    line = line_of(path, bad_line)
    assert message.startswith(f"{path}:{line}:"), message
    for word in words:
        assert word in message, message


def test_bad_overrides_are_named(diamond):
    with pytest.raises(SceneError, match=r"^overrides: unknown key '\[sensor\] nosie'"):
        read_config(diamond, {"sensor": {"nosie": 0.0}})
    with pytest.raises(SceneError, match="overrides: unknown key 'sensors'"):
        read_config(diamond, {"sensors": {}})
    with pytest.raises(SceneError, match=r"\[plant.actuator\] backlash must be a number"):
        read_config(diamond, {"plant": {"actuator": {"backlash": "big"}}})


def test_factory_rejects_bad_arguments(diamond):
    with pytest.raises(ValueError, match="sensor must be one of ideal, camera, got 'sonar'"):
        make_simulated_robot(diamond, sensor="sonar")
    with pytest.raises(ValueError, match=re.escape("loss: range [120, 100]")):
        make_simulated_robot(diamond, loss=[(120, 100)])
    with pytest.raises(ValueError, match="dt must be a period > 0"):
        make_simulated_robot(diamond, dt=0.0, overrides={"plant": {"mesh": "diamond.vtu"}})


def _doc_row(key: str) -> str:
    """The row of key ``key`` in docs/plant.md's ``[plant]`` keys table."""
    section = DOCS.read_text().split("### `[plant]`", 1)[1].split("###", 1)[0]
    return next(line for line in section.splitlines() if line.startswith(f"| `{key}` |"))


def test_documented_plant_defaults_are_the_codes():
    from softservo.plant import config

    assert f'`"{config.DEFAULT_LAW}"`' in _doc_row("law")
    assert f"{config.DEFAULT_MODULUS_RATIO:g} × the model's" in _doc_row("young_modulus")
    assert f"the model's + {config.DEFAULT_POISSON_SHIFT:g}" in _doc_row("poisson_ratio")
    shift = f"{1e3 * config.DEFAULT_ATTACH_SHIFT:.1f} mm towards its pull point"
    assert shift in _doc_row("attach_offset")
    assert set(config.DEFAULT_PLANT_SOLVER) == {"rtol"}  # the policy is the model scene's
    rtol = f"{config.DEFAULT_PLANT_SOLVER['rtol']:.0e}".replace("e-0", "e-")
    assert _doc_row("rtol").startswith(f"| `rtol` | {rtol} |")
    assert "the model scene's" in _doc_row("factor_policy")


def test_default_offset_moves_each_attachment_towards_its_pull_point():
    from softservo.plant import plant_scene

    finger = softservo.find_scene("finger")  # no [plant] table; its cable leaves the root along -x
    plant, _ = read_config(finger)
    assert plant.attach_offset is None
    moved = plant_scene(finger, plant).cables[0].attach - finger.cables[0].attach
    assert np.allclose(moved, [1e-3, 0.0, 0.0], atol=1e-15)
    # an explicit offset is added as it is
    plant, _ = read_config(finger, {"plant": {"attach_offset": [0.0, 2.0, 0.0]}})
    moved = plant_scene(finger, plant).cables[0].attach - finger.cables[0].attach
    assert np.allclose(moved, [0.0, 2e-3, 0.0], atol=1e-15)
