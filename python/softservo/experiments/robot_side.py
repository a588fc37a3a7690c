"""The robot of a run as the runner drives it: one with ground truth, or one with hardware safety.

A robot declares its `softservo.interface.RobotCapabilities`; `side_for` reads them once and
returns the run's side of that robot: `SimulatedSide` (a `SimulatedPlant`: the metrics and
the gain check use its true effector and tensions) or `HardwareSide` (a `SafeRobot`: opened
before the run, its first marker checked, its bus timings in every step's line, its
shutdown at the end of every run). The runner calls the same methods on both; what differs
between a simulated and a real robot is written here and nowhere else.

`open_side` gives the side of the robot the caller gave or of the spec's ``robot_file``
(opened), `simulated_side` that of the scene's simulated robot (built once the model is).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from softservo.control.background_model import BackgroundModel
from softservo.control.predictor import ModelRobot
from softservo.control.records import StepRecord
from softservo.control.selection import SelectedRobot
from softservo.experiments import plant_factory
from softservo.experiments.guards import gain_warnings
from softservo.experiments.hardware_metrics import hardware_timings
from softservo.experiments.log import RunLog
from softservo.experiments.loop_budget import (
    SkippingPacer,
    budget_summary,
    read_step_lines,
    step_budget,
)
from softservo.experiments.model_order import ModelChoice, in_background
from softservo.experiments.realtime import Pacer
from softservo.experiments.spec import ExperimentSpec
from softservo.interface import DrivenRobot, RobotInterface, SafeRobot, SimulatedPlant
from softservo.scene import Scene

#: What a step's truth is: the effector (m) and the cable tensions (N) or None.
Truth = tuple[np.ndarray, np.ndarray | None]


class RobotSetupError(RuntimeError):
    """The robot the spec names cannot be set up (a robot file that does not fit the scene)."""


class SimulatedSide:
    """A robot with ground truth: the metrics are the truth's.

    Parameters
    ----------
    plant : SimulatedPlant
        The robot (``capabilities.ground_truth`` True).
    """

    #: The log's ``truth`` is the measurement (False: the robot's own ground truth).
    measured = False
    #: The robot clamps nothing beyond the run's ranges: what the run sends is what it got.
    command_sent = None

    def __init__(self, plant: SimulatedPlant) -> None:
        self.base: DrivenRobot = plant
        self.plant: SimulatedPlant = plant
        self.with_tension = plant.capabilities.tension
        self._truth: Truth = (np.full(plant.n_effector_dofs, np.nan), None)

    @property
    def robot(self) -> RobotInterface:
        """The robot as the controller drives it (narrowed by `select`)."""
        return self.plant

    @property
    def origin(self) -> np.ndarray | None:
        """None: the path is placed on the model's settled effector."""
        return None

    def check_start(self, model: ModelRobot) -> None:
        """Nothing to check: the simulated robot starts at the model's rest."""

    def prepare_loop(
        self, model: ModelRobot, choice: ModelChoice | None, say: Callable[[str], None]
    ) -> tuple[ModelRobot, list[str]]:
        """The model as built, no warnings."""
        return model, []

    def select(self, axes: tuple[int, ...]) -> None:
        """Servo only these effector coordinates (truth narrowed alike)."""
        self.plant = SelectedRobot(self.plant, axes)

    def gain_warnings(
        self, spec: ExperimentSpec, model: ModelRobot, say: Callable[[str], None]
    ) -> list[str]:
        """Gains beyond the exact stable bound of this robot's true J and the model's."""
        say("checking the gains against the stable bound")
        return gain_warnings(spec.controller, spec.config, model, self.plant)

    def metadata(self) -> dict[str, Any]:
        """Nothing beyond the run's own settings."""
        return {}

    def sensor(self, spec: ExperimentSpec) -> str:
        """The simulated sensor of the spec."""
        return spec.sensor

    def pacer(self, spec: ExperimentSpec) -> Pacer | SkippingPacer | None:
        """Paced at the spec's ``realtime_hz``, if any."""
        return None if spec.realtime_hz is None else Pacer(spec.realtime_hz)

    def start(self, folder: Path, initial: np.ndarray | None = None) -> None:
        """Nothing to attach; the simulated robot starts as the controller does."""

    def before_step(self) -> None:
        """Note the truth the coming read sees: the state after the last period."""
        tension = plant_factory.true_tension(self.plant) if self.with_tension else None
        self._truth = plant_factory.truth_of(self.plant), tension

    def after_step(self, record: StepRecord, extra: dict[str, Any]) -> tuple[Truth, float]:
        """The step's truth (noted before it), and its compute time (read and control)."""
        return self._truth, record.times["read"] + record.times["control"]

    def finish(self, ended: str) -> None:
        """Nothing to shut down."""

    def close(self, reason: str) -> None:
        """Nothing to release."""

    def summary(self, summary: dict[str, Any], folder: Path, run_log: RunLog | None) -> None:
        """Nothing to add."""


class HardwareSide:
    """A robot with hardware safety: metrics from the measurements, shutdown at the end.

    Parameters
    ----------
    robot : SafeRobot
        The robot (``capabilities.hardware_safety`` True), open.
    """

    measured = True

    def __init__(self, robot: SafeRobot) -> None:
        self.base: DrivenRobot = robot
        self.hardware = robot
        self.view: RobotInterface = robot
        self.background: BackgroundModel | None = None
        self.skipping: SkippingPacer | None = None
        self.shutdown: dict[str, Any] | None = None
        self._age: int | None = None

    @property
    def robot(self) -> RobotInterface:
        """The robot as the controller drives it (narrowed by `select`)."""
        return self.view

    @property
    def origin(self) -> np.ndarray | None:
        """The robot's first marker, where a marker-using run places its path."""
        return self.hardware.origin

    def command_sent(self) -> np.ndarray:
        """The last command as the robot sent it (after its speed limit)."""
        return self.hardware.command_sent

    def check_start(self, model: ModelRobot) -> None:
        """Refuse a first marker far from the model's rest, before anything moves."""
        self.hardware.check_start(model)

    def prepare_loop(
        self, model: ModelRobot, choice: ModelChoice | None, say: Callable[[str], None]
    ) -> tuple[ModelRobot, list[str]]:
        """Warn about the bus's latency; a full-order model too slow for the period runs apart.

        Such a model runs on a worker thread: its equilibrium then lags the commands by a
        period or more, logged every step (``model_age_periods``).
        """
        warnings = self.hardware.loop_warnings()
        if choice is not None and choice.order == "full":
            say("timing the full-order model")
            model, self.background = in_background(model, choice, float(self.hardware.dt))
        return model, warnings

    def select(self, axes: tuple[int, ...]) -> None:
        """Servo only these effector coordinates."""
        self.view = SelectedRobot(self.view, axes)

    def gain_warnings(
        self, spec: ExperimentSpec, model: ModelRobot, say: Callable[[str], None]
    ) -> list[str]:
        """None: without the robot's true J there is no bound to check against."""
        return []

    def metadata(self) -> dict[str, Any]:
        """The robot's settings; the log's truth is measured, by markers."""
        return {"hardware": self.hardware.describe(), "truth": "measured", "sensor": "markers"}

    def sensor(self, spec: ExperimentSpec) -> str:
        """The tracker's markers."""
        return "markers"

    def pacer(self, spec: ExperimentSpec) -> Pacer | SkippingPacer | None:
        """The robot's own rate; a late period is skipped, never queued."""
        rate = self.hardware.capabilities.rate_hz
        self.skipping = None if rate is None else SkippingPacer(rate)
        return self.skipping

    def start(self, folder: Path, initial: np.ndarray | None = None) -> None:
        """The robot's events go to the run folder; the robot goes to the initial command."""
        self.hardware.attach_log(folder)
        if initial is not None:
            self.hardware.approach(initial)

    def before_step(self) -> None:
        """No truth before the step (the step measures it); note the model's age now."""
        # how many commands old the background model's equilibrium is as the step reads it
        self._age = self.background.age if self.background is not None else None

    def after_step(self, record: StepRecord, extra: dict[str, Any]) -> tuple[Truth, float]:
        """The measurement as truth; the bus timings and the period's budget into ``extra``.

        On hardware the whole period counts as compute: marker read, control, bus.
        """
        extra.update(self.hardware.step_log())
        extra.update(step_budget(record.times.to_dict(), extra, float(self.hardware.dt)))
        if self._age is not None:
            extra["model_age_periods"] = self._age
        return (record.measured, None), record.times["loop"]

    def finish(self, ended: str) -> None:
        """Cables back to zero, torque off, whatever ended the run; the worker stopped."""
        self.shutdown = self.hardware.shutdown(ended)
        if self.background is not None:
            self.background.close()

    def close(self, reason: str) -> None:
        """Shut down a robot the run could not start (a no-op after `finish`)."""
        if self.shutdown is None:
            self.finish(reason)

    def summary(self, summary: dict[str, Any], folder: Path, run_log: RunLog | None) -> None:
        """The period's budget, the bus and marker timings, the marker counts, the shutdown."""
        if self.skipping is not None and run_log is not None:
            lines = read_step_lines(folder)
            budget = budget_summary(lines, self.skipping.period, self.skipping.skipped)
            summary["realtime"]["budget"] = budget
        if self.shutdown is not None:
            summary["ended"] = self.shutdown["reason"]
            timings = hardware_timings(run_log) if run_log is not None else {}
            markers = self.hardware.marker_summary()
            summary["hardware"] = {**timings, **markers, "shutdown": self.shutdown}


RobotSide = SimulatedSide | HardwareSide


def side_for(robot: DrivenRobot) -> RobotSide:
    """The run's side of a robot, from the capabilities it declares.

    Raises
    ------
    ValueError
        A robot that declares no capabilities, or declares one it does not implement.
    """
    if not isinstance(robot, DrivenRobot):
        raise ValueError(
            f"{type(robot).__name__} declares no capabilities: a robot a run drives is a "
            "softservo.interface.DrivenRobot (capabilities and cable_ranges besides the interface)"
        )
    if robot.capabilities.hardware_safety:
        if not isinstance(robot, SafeRobot):
            raise ValueError(
                f"{type(robot).__name__} declares hardware safety but does not implement "
                "softservo.interface.SafeRobot (check_start, shutdown, ...)"
            )
        return HardwareSide(robot)
    return SimulatedSide(plant_factory.simulated(robot))


def open_side(spec: ExperimentSpec, scene: Scene, plant: DrivenRobot | None) -> RobotSide | None:
    """The side of the robot given, else of the spec's robot file, opened; else None.

    None: the run's robot is the scene's simulated robot (`simulated_side`), built once the
    model is (a scene the model cannot be built of is named as the model's error).

    Raises
    ------
    RobotSetupError
        The spec's robot file does not fit the scene (the reason named).
    softservo.interface.RobotStop
        The hardware refused to start (torque is off).
    """
    if plant is not None:
        return side_for(plant)
    if spec.robot_file is None:
        return None
    from softservo.hardware import open_robot

    try:
        robot = open_robot(spec.robot_file, scene, spec.controller, spec.rate_hz)
    except ValueError as exc:
        raise RobotSetupError(str(exc)) from None
    return side_for(robot)


def simulated_side(spec: ExperimentSpec, scene: Scene) -> RobotSide:
    """The side of the scene's simulated robot with the spec's sensor, loss, seed, overrides."""
    plant = plant_factory.build_plant(
        scene, spec.sensor, spec.loss, spec.seed, spec.plant_overrides
    )
    return side_for(plant)
