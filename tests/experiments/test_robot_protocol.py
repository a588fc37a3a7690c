"""Every robot declares its capabilities, and the runner goes by them (interface.DrivenRobot)."""

import json
from pathlib import Path

import numpy as np
import pytest

import softservo
from softservo.cable_ranges import CableRanges
from softservo.control import AnalyticPlant, AnalyticRobot
from softservo.control.selection import SelectedRobot
from softservo.experiments import ExperimentSpec, TrajectorySpec, run_experiment
from softservo.experiments.robot_side import HardwareSide, SimulatedSide, side_for
from softservo.interface import (
    SIMULATED,
    DrivenRobot,
    Measurement,
    RobotCapabilities,
    SafeRobot,
    SimulatedPlant,
)

from .conftest import make_standin


def test_the_simulated_and_stand_in_robots_declare_ground_truth():
    coarse = {"plant": {"mesh": "diamond.vtu"}}
    from softservo.plant import make_simulated_robot

    for robot, markers, tension in (
        (make_simulated_robot("diamond", overrides=coarse), "ideal", True),
        (make_simulated_robot("diamond", sensor="camera", overrides=coarse), "camera", True),
        (AnalyticPlant(AnalyticRobot()), "ideal", True),
    ):
        assert isinstance(robot, SimulatedPlant) and not isinstance(robot, SafeRobot)
        caps = robot.capabilities
        assert (caps.markers, caps.ground_truth, caps.tension) == (markers, True, tension)
        assert not caps.hardware_safety and caps.rate_hz is None
        assert isinstance(side_for(robot), SimulatedSide)


def test_a_simulated_robot_declares_its_sensor_latency(scene_path):
    from softservo.plant import make_simulated_robot

    late = {"plant": {"mesh": "diamond.vtu"}, "sensor": {"latency": 2}}
    assert make_simulated_robot("diamond", overrides=late).capabilities.latency == 2
    assert make_standin(scene_path, latency=3).capabilities.latency == 3
    with pytest.raises(ValueError, match="latency must be whole periods >= 0"):
        RobotCapabilities(markers="ideal", ground_truth=True, latency=-1)


def test_the_emulators_robots_declare_their_model_markers():
    from softservo.emulator.exact import ExactRobot
    from softservo.emulator.linear_robot import LinearRobot
    from softservo.plant.config_read import read_config

    scene = softservo.find_scene("diamond")
    linear = LinearRobot(scene, 0.02)
    exact = ExactRobot(scene, softservo.Robot(scene), 0.02, read_config(scene)[0].actuator)
    assert linear.capabilities == RobotCapabilities(markers="model", ground_truth=True)
    assert isinstance(linear.cable_ranges, CableRanges)
    assert exact.capabilities.tension and exact.cable_ranges is None
    for robot in (linear, exact):
        assert isinstance(robot, SimulatedPlant)
        robot.send(np.full(robot.n_actuators, 0.001))
        truth = robot.truth()
        assert np.allclose(truth.effector, robot.read().position)
        assert robot.true_jacobian().shape == (robot.n_effector_dofs, robot.n_actuators)


def test_the_hardware_robot_has_every_member_of_a_safe_robot():
    hardware = pytest.importorskip("softservo.hardware")
    members = {
        name
        for protocol in (SafeRobot, DrivenRobot)
        for name in vars(protocol)
        if not name.startswith("_")
    }
    assert {"capabilities", "cable_ranges", "shutdown", "check_start"} <= members
    robot_class = hardware.HardwareRobot
    assert members <= set(dir(robot_class)) | {"cable_ranges"}  # an attribute, set in __init__
    assert not hasattr(robot_class, "is_hardware")


def test_a_selected_robot_keeps_the_capabilities_of_its_base():
    plant = AnalyticPlant(AnalyticRobot())
    selected = SelectedRobot(plant, (0,))
    assert isinstance(selected, SimulatedPlant)
    assert selected.capabilities == plant.capabilities and selected.cable_ranges is None


def test_capabilities_are_one_of_simulated_or_real():
    with pytest.raises(ValueError, match="exactly one"):
        RobotCapabilities(markers="zmq", ground_truth=False)
    with pytest.raises(ValueError, match="exactly one"):
        RobotCapabilities(markers="zmq", ground_truth=True, hardware_safety=True)
    with pytest.raises(ValueError, match="tension is part of the ground truth"):
        RobotCapabilities(markers="zmq", ground_truth=False, tension=True, hardware_safety=True)
    with pytest.raises(ValueError, match="rate_hz must be a finite rate > 0"):
        RobotCapabilities(markers="zmq", ground_truth=False, hardware_safety=True, rate_hz=0.0)


class _Interface:
    """A robot interface and nothing more."""

    n_actuators, n_effector_dofs, dt = 4, 3, 0.02

    def read(self):
        return Measurement(0.0, np.zeros(3), True)

    def send(self, command):
        pass


def test_a_robot_without_capabilities_or_with_unkept_promises_is_refused():
    with pytest.raises(ValueError, match="declares no capabilities"):
        side_for(_Interface())

    class Unsafe(_Interface):  # says it is hardware, has no shutdown
        capabilities = RobotCapabilities(markers="zmq", ground_truth=False, hardware_safety=True)
        cable_ranges = None

    assert isinstance(Unsafe(), DrivenRobot)
    with pytest.raises(ValueError, match=r"does not implement softservo\.interface\.SafeRobot"):
        side_for(Unsafe())


class FakeHardware(_Interface):
    """A `SafeRobot` over the stand-in: the runner's hardware side, without a bus."""

    def __init__(self, plant, rate_hz=200.0):
        self.plant, self.calls = plant, []
        self.n_actuators, self.n_effector_dofs = plant.n_actuators, plant.n_effector_dofs
        self.dt = 1.0 / rate_hz
        self.capabilities = RobotCapabilities(
            markers="zmq", ground_truth=False, hardware_safety=True, rate_hz=rate_hz
        )
        self.cable_ranges = None
        self.origin = None
        self.command_sent = np.zeros(plant.n_actuators)

    def read(self):
        return self.plant.read()

    def send(self, command):
        self.command_sent = np.asarray(command, dtype=float).copy()
        self.plant.send(command)

    def check_start(self, model):
        self.calls.append("check_start")

    def loop_warnings(self):
        return ["a bus warning"]

    def describe(self):
        return {"robot_file": "fake.toml"}

    def attach_log(self, folder):
        self.calls.append("attach_log")

    def approach(self, command):
        self.calls.append("approach")
        self.command_sent = np.asarray(command, dtype=float).copy()
        self.plant.send(command)
        return 1

    def step_log(self):
        return {"bus_s": 0.001, "marker_age_s": 0.002}

    def marker_summary(self):
        return {"marker_frames_received": 3}

    def shutdown(self, reason):
        self.calls.append(f"shutdown: {reason}")
        return {"reason": reason, "settled_at_zero": True, "torque_off": True}


def test_the_runner_drives_a_safe_robot_through_its_hardware_side(scene_path, tmp_path):
    robot = FakeHardware(make_standin(scene_path))
    assert isinstance(robot, SafeRobot) and isinstance(side_for(robot), HardwareSide)
    spec = ExperimentSpec(
        steps=6, settle_steps=0, trajectory=TrajectorySpec(lift=0.005, approach_steps=2)
    )
    result = run_experiment(spec, scene_path, tmp_path, plant=robot, progress=False, plots=False)
    assert robot.calls == ["check_start", "attach_log", "shutdown: completed"]
    summary = result.summary
    assert summary["sensor"] == "markers" and summary["ended"] == "completed"
    assert summary["warnings"] == ["a bus warning"]
    assert summary["hardware"]["shutdown"]["torque_off"] is True
    assert summary["realtime"]["realtime_hz"] == 200.0 and "budget" in summary["realtime"]
    line = json.loads((Path(tmp_path) / "steps.jsonl").read_text().splitlines()[0])
    assert line["bus_s"] == 0.001 and line["robot_tension"] is None  # measured: no tensions
    assert line["truth"] == line["measured"]


def test_a_run_that_cannot_start_leaves_the_robot_shut_down(scene_path, tmp_path):
    robot = FakeHardware(make_standin(scene_path))
    spec = ExperimentSpec(steps=3, allocation="qp", trajectory=TrajectorySpec(radius=5.0))
    with pytest.raises(softservo.experiments.circle.UnreachableCircleError):
        run_experiment(spec, scene_path, tmp_path / "run", plant=robot, progress=False)
    assert robot.calls[-1] == "shutdown: the run could not start"


def test_the_spec_is_the_run_and_names_its_keys(tmp_path):
    with pytest.raises(ValueError, match="rate_hz sets the control rate of a robot_file run"):
        ExperimentSpec(rate_hz=50.0)
    with pytest.raises(ValueError, match="with robot_file the markers are the tracker's"):
        ExperimentSpec(robot_file=Path("robot.toml"), loss=((1, 2),))
    with pytest.raises(ValueError, match="model_order full chooses among the scene's models"):
        ExperimentSpec(model_order="full", model_file=Path("cal.toml"))
    with pytest.raises(ValueError, match="model_order must be one of"):
        ExperimentSpec(model_order="half")
    spec = ExperimentSpec(robot_file="robot.toml", rate_hz=100.0, out=str(tmp_path))
    assert spec.robot_file == Path("robot.toml") and spec.on_hardware and spec.out == tmp_path
    as_json = spec.to_dict()
    assert as_json["robot_file"] == "robot.toml" and as_json["rate_hz"] == 100.0
    with pytest.raises(ValueError, match="out is not set: the run needs a folder"):
        run_experiment(ExperimentSpec(steps=1), "diamond")


def test_for_scene_fills_in_the_control_table(tmp_path):
    scene = softservo.find_scene("finger")
    resolved = ExperimentSpec().for_scene(scene)
    assert resolved.trajectory.axes == tuple(scene.control_axes)
    assert resolved.allocation == (scene.control_allocation or "auto")
    given = ExperimentSpec(allocation="qp", trajectory=TrajectorySpec(axes=(0,))).for_scene(scene)
    assert given.allocation == "qp" and given.trajectory.axes == (0,)
    assert SIMULATED.ground_truth


def test_the_command_line_names_the_robot_keys_by_its_options():
    from softservo.cli.flag_names import error_text

    try:
        ExperimentSpec(rate_hz=50.0)
    except ValueError as exc:
        text = error_text("run", exc)
    assert text.startswith("--rate sets the control rate of a --robot run (--realtime paces")


def test_the_scenes_loss_mode_applies_where_the_controllers_is_not_set():
    from softservo.control import ControllerConfig

    pneunet = softservo.find_scene("pneunet")
    assert pneunet.control_loss_mode == "carry"
    assert ExperimentSpec().for_scene(pneunet).config.mode_while_lost == "carry"
    paper = ExperimentSpec(config=ControllerConfig(loss_mode="converge")).for_scene(pneunet)
    assert paper.config.mode_while_lost == "converge"  # set: the scene does not override
    diamond = softservo.find_scene("diamond")
    assert diamond.control_loss_mode is None
    assert ExperimentSpec().for_scene(diamond).config.mode_while_lost == "converge"
