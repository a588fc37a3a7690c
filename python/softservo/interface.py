"""What a controller may see of a robot, simulated or real, and what a run may ask of it.

A controller sends absolute cable displacements and reads the time, the measured effector
position and whether that measurement is valid (markers seen): `RobotInterface`. Nothing
else: ground truth of a simulated robot is read through `SimulatedPlant`, for metrics and
analysis only. A robot that an experiment runs on is a `DrivenRobot`: the interface plus its
declared `RobotCapabilities` (where its markers come from, whether it has ground truth and
cable tensions, whether it needs the hardware safety of `SafeRobot`, its own control rate),
on which the runner dispatches (docs/contracts.md, "Robot interface").
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import numpy as np

from softservo.cable_ranges import CableRanges


class RobotStop(RuntimeError):
    """The robot asks the run to stop: it ends safely (at rest, torque off), then is reported.

    Real robots raise subclasses of it (`softservo.hardware.HardwareStop`); the experiment
    runner catches this base, so it needs nothing of the hardware extra.
    """


@dataclass(frozen=True)
class Measurement:
    """One reading of the robot's effector.

    Attributes
    ----------
    time : float
        Time of the reading (s) on the robot's clock.
    position : numpy.ndarray
        Measured effector position, shape (n_effector_dofs,), in m. Meaningless (may hold
        NaN) when ``valid`` is False.
    valid : bool
        False when the markers were not seen (image feature loss).
    """

    time: float
    position: np.ndarray
    valid: bool


@dataclass(frozen=True)
class RobotCapabilities:
    """What a robot can tell and needs beyond `RobotInterface`, declared by the robot itself.

    Attributes
    ----------
    markers : str
        Where its measurements come from: ``"ideal"`` or ``"camera"`` (a simulated sensor),
        ``"model"`` (the effector computed exactly), ``"zmq"`` or ``"natnet"`` (a tracker's
        live stream).
    ground_truth : bool
        It implements `SimulatedPlant` (``truth()``, ``true_jacobian()``): the metrics and the
        gain check use its true effector. Without it the metrics are the measurements'.
    tension : bool
        Its ground truth includes the cable tensions.
    hardware_safety : bool
        It implements `SafeRobot`: it is opened before the run, logs its own events and bus
        timings, and ``shutdown`` must end every run (cables back to zero, torque off).
    rate_hz : float or None
        The control rate it runs at (a robot file's ``[loop] rate_hz``): the run is paced at
        it and a late period is skipped. None: it runs at whatever pace the run asks.
    latency : int
        Periods between a state and the read that reports it, where the robot knows it (a
        simulated sensor's); the gain check's loop delay. 0 for a real robot.
    """

    markers: str
    ground_truth: bool
    tension: bool = False
    hardware_safety: bool = False
    rate_hz: float | None = None
    latency: int = 0

    def __post_init__(self) -> None:
        if self.ground_truth == self.hardware_safety:
            raise ValueError(
                "a robot has ground truth (simulated) or hardware safety (real), exactly one: "
                f"got ground_truth={self.ground_truth}, hardware_safety={self.hardware_safety}"
            )
        if self.tension and not self.ground_truth:
            raise ValueError("tension is part of the ground truth: it needs ground_truth")
        if self.rate_hz is not None and not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be a finite rate > 0 Hz, got {self.rate_hz!r}")
        if isinstance(self.latency, bool) or not isinstance(self.latency, int) or self.latency < 0:
            raise ValueError(f"latency must be whole periods >= 0, got {self.latency!r}")


#: What a simulated robot with a simulated sensor declares (`softservo.plant`, the stand-ins).
SIMULATED = RobotCapabilities(markers="ideal", ground_truth=True, tension=True)


@runtime_checkable
class RobotInterface(Protocol):
    """The small interface every robot backend (plant or hardware) implements."""

    @property
    def n_actuators(self) -> int:
        """Number of cables."""
        ...

    @property
    def n_effector_dofs(self) -> int:
        """Length of the measured effector vector (3 per marker)."""
        ...

    @property
    def dt(self) -> float:
        """Control period (s)."""
        ...

    def send(self, cable_displacement: np.ndarray) -> None:
        """Command absolute cable displacements (m, positive = pulled) and advance one period."""
        ...

    def read(self) -> Measurement:
        """The latest effector measurement."""
        ...


@runtime_checkable
class DrivenRobot(RobotInterface, Protocol):
    """A robot an experiment runs on: the interface, its capabilities and its cable ranges.

    The runner (`softservo.experiments.run_experiment`) reads ``capabilities`` once and
    takes the simulated path (`SimulatedPlant`) or the hardware one (`SafeRobot`) from it;
    it asks a robot nothing that its capabilities do not promise.
    """

    @property
    def capabilities(self) -> RobotCapabilities:
        """What the robot can tell and needs (see `RobotCapabilities`)."""
        ...

    @property
    def cable_ranges(self) -> CableRanges | None:
        """The robot's own limits on each cable (servo limits, a robot file's), or None.

        A run narrows the scene's ranges by them (`softservo.experiments.cable_limits`).
        """
        ...


class GroundTruth(Protocol):
    """What a simulated robot knows of itself that a real one cannot tell (metrics only)."""

    @property
    def effector(self) -> np.ndarray:
        """True effector position, shape (n_effector_dofs,), in m."""
        ...

    @property
    def cable_tension(self) -> np.ndarray | None:
        """True cable tensions (N), or None when the robot does not know them."""
        ...


@runtime_checkable
class SimulatedPlant(DrivenRobot, Protocol):
    """A simulated robot: a `DrivenRobot` plus its ground truth, for metrics and analysis.

    Controllers never see these two methods; the runner's metrics and the stability analysis
    (Theorem 1's γ needs the robot's own J) do. `softservo.plant.SimulatedRobot` and
    `softservo.control.AnalyticPlant` implement it (``capabilities.ground_truth`` True).
    """

    def truth(self) -> GroundTruth:
        """Ground truth after the last period."""
        ...

    def true_jacobian(self) -> np.ndarray:
        """The robot's own J now, shape (n_effector_dofs, n_actuators), m/m."""
        ...


@runtime_checkable
class SafeRobot(DrivenRobot, Protocol):
    """A real robot (servos and a tracker): a `DrivenRobot` with the safety every run needs.

    ``capabilities.hardware_safety`` is True. `softservo.hardware.HardwareRobot` implements
    it, for servos on a bus and for the emulated ones of ``softservo emulate`` alike.
    The runner calls, in order: ``check_start`` once the model is built (before anything
    moves), ``loop_warnings``, ``attach_log`` when the run folder is claimed, ``approach``
    before the first period, ``step_log`` after every period, and ``shutdown`` whatever
    ended the run (with signals held).
    """

    @property
    def origin(self) -> np.ndarray | None:
        """Where the run places its path (the first valid marker), or None: the model's rest."""
        ...

    @property
    def command_sent(self) -> np.ndarray:
        """The last command as sent after the robot's own clamps (speed limit), m."""
        ...

    def check_start(self, model: Any) -> None:
        """Refuse a start far from the model's rest (raises `RobotStop`)."""
        ...

    def loop_warnings(self) -> list[str]:
        """Warnings about the loop's rate (a bus adapter slower than the period)."""
        ...

    def describe(self) -> dict[str, Any]:
        """The robot's settings, for ``run.json``."""
        ...

    def approach(self, command: np.ndarray) -> int:
        """Bring the inputs to ``command`` within the speed limit, then hold; periods taken."""
        ...

    def attach_log(self, folder: str | Path) -> None:
        """Write the robot's events into the run folder from now on."""
        ...

    def step_log(self) -> dict[str, Any]:
        """The last period's timings and states, for the step log."""
        ...

    def marker_summary(self) -> dict[str, Any]:
        """The marker stream's counts, for the summary."""
        ...

    def shutdown(self, reason: str) -> dict[str, Any]:
        """Cables back to zero, torque off (idempotent); what was done, for the summary."""
        ...
