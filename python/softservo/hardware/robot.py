"""A real robot as a `softservo.interface.SafeRobot`: servos, markers and safety.

`HardwareRobot.send` clamps the command (`CommandLimits`), turns cable displacements into
servo positions, writes them in one bus transaction and reads the present positions back
for the log; `read` returns the newest marker frame (waiting up to ``new_frame_wait`` for
one that arrived after the last command), which counts as lost when invalid or older than
``stale_after``. With closed loop alone (no model to fall back on) markers lost longer than
``lost_stop_after`` stop the run (`MarkersLostStop`).

`shutdown(reason)` ends every run, whatever ended it (last step, error, SIGINT, SIGTERM):
every cable goes back to delta = 0 at ``max_speed``, one command per period, the zero goal
is held until the servos read back there, then torque goes off. The runner calls it with
signals held, so a second Ctrl-C cannot cut it short. Events (open, shutdown) go to
``hardware.jsonl`` in the run folder as they happen.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import IO, Any

import numpy as np

from softservo.cable_ranges import CableRanges
from softservo.hardware.errors import BusError, MarkersLostStop
from softservo.hardware.first_marker import (
    MARKER_CONTROLLERS,
    check_initial_error,
    wait_first_marker,
)
from softservo.hardware.frame_wait import FrameWaitLimit
from softservo.hardware.markers import MarkerReading
from softservo.hardware.robot_file import (
    MarkerSettings,
    RobotFile,
    check_against_scene,
    read_robot_file,
)
from softservo.hardware.safety import CommandLimits, LossTimer
from softservo.interface import Measurement, RobotCapabilities
from softservo.scene import Scene

EVENTS_FILE = "hardware.jsonl"
#: How long `open` waits for a first marker frame (a publisher may be starting).
FIRST_FRAME_WAIT_S = 2.0
#: How long `shutdown` waits for the servos to reach zero before torque goes off.
SETTLE_TIMEOUT_S = 1.0
#: How long `HardwareRobot.approach` holds its goal before the loop starts (s): the servos'
#: own lag and the body's settling, a few of the servos' time constants.
APPROACH_HOLD_S = 0.5


class HardwareRobot:
    """Servos and a marker stream as a `SafeRobot` (build it with `open_robot`).

    Parameters
    ----------
    robot_file : RobotFile
        The robot file read.
    scene : Scene
        The scene (cable limits and count).
    bus : DynamixelBus or SerialBridge
        The servo backend.
    markers : ZmqMarkers or NatNetMarkers
        The marker source.
    stop_when_lost : bool
        Stop after ``lost_stop_after`` s of lost markers (closed loop alone).
    needs_markers : bool
        The controller uses the markers: `open` waits for the first valid one before the
        servos are set up, and `check_start` refuses one far from the model's rest.
    """

    def __init__(
        self,
        robot_file: RobotFile,
        scene: Scene,
        bus: Any,
        markers: Any,
        stop_when_lost: bool,
        needs_markers: bool = False,
    ) -> None:
        self.file = robot_file
        self.settings = robot_file.actuators
        self.scene = scene
        self.bus = bus
        self.markers = markers
        self.stop_when_lost = stop_when_lost
        self.needs_markers = bool(needs_markers)
        self.first_marker: MarkerReading | None = None
        self.rate_hz = float(robot_file.rate_hz)
        wait = robot_file.markers.new_frame_wait
        self.new_frame_wait = 0.5 / self.rate_hz if wait is None else float(wait)
        self.frame_wait = FrameWaitLimit(1.0 / self.rate_hz, self.new_frame_wait)
        self._waited = 0.0
        self._wait_limit = self.new_frame_wait
        self._read_end: float | None = None  # this period's read ended (perf_counter)
        lower, upper, speed = self._file_limits()
        self.cable_ranges = CableRanges.of_scene(scene).narrowed(
            lower=lower, upper=upper, why=f"robot file {robot_file.path.name}"
        )
        self.limits = CommandLimits(
            self.cable_ranges.upper, speed, 1.0 / self.rate_hz, self.cable_ranges.lower
        )
        self.cable_names = [c.name for c in scene.cables] + [c.name for c in scene.cavities]
        self._zero = np.zeros(self.n_actuators)
        self._command = np.zeros(self.n_actuators)
        self._in_flight: np.ndarray | None = None
        self._present = np.zeros(self.n_actuators)
        self._loss = LossTimer()
        self._reading: MarkerReading | None = None
        self._step_log: dict[str, Any] = {}
        self._events: IO[str] | None = None
        self._t0 = time.monotonic()
        self.opened = False
        self.latency_timer_ms: int | None = None  # the USB adapter's, when it has one
        self.shut_down: dict[str, Any] | None = None

    # Robot (softservo.interface.SafeRobot).
    @property
    def capabilities(self) -> RobotCapabilities:
        """A tracker's markers, no ground truth, hardware safety, the robot file's rate."""
        return RobotCapabilities(
            markers=self.file.markers.source,
            ground_truth=False,
            hardware_safety=True,
            rate_hz=self.rate_hz,
        )

    @property
    def n_actuators(self) -> int:
        """Number of inputs: the cables, then the pressure channels (``[[actuators.cavity]]``)."""
        return self.n_cables + len(self.settings.cavities)

    @property
    def n_cables(self) -> int:
        """Number of cables."""
        return int(self.settings.direction.size)

    def _file_limits(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The robot file's lower and upper bound and speed of every input (m, m/s; Pa, Pa/s).

        A pressure channel's bounds are its ``pressure_range`` (the board's regulator reaches
        no further) narrowed by its ``max_pressure``.
        """
        s, channels = self.settings, self.settings.cavities
        nc = self.n_cables
        lower = [s.min_displacement] * nc + [c.pressure_range[0] for c in channels]
        upper = [s.max_displacement] * nc + [
            min(c.pressure_range[1], c.max_pressure) for c in channels
        ]
        speed = [s.max_speed] * nc + [c.max_rate for c in channels]
        return np.array(lower), np.array(upper), np.array(speed)

    @property
    def n_effector_dofs(self) -> int:
        """One marker: 3."""
        return 3

    @property
    def dt(self) -> float:
        """Control period (s): 1 / ``[loop] rate_hz``."""
        return 1.0 / self.rate_hz

    def read(self) -> Measurement:
        """The newest marker frame (``valid`` False when lost, stale or invalid).

        Waits up to ``[markers] new_frame_wait`` (default half a period) for a frame that
        arrived after the last command, so a tracker streaming at the control rate, or a
        robot answering late, is read after that command, not a period behind it; never so
        long that the rest of the period's work would overrun it (`FrameWaitLimit`).
        """
        t0 = time.perf_counter()
        self._wait_limit = self.frame_wait.seconds
        reading = self.markers.read(wait_s=self._wait_limit)
        self._read_end = time.perf_counter()
        self._waited = self._read_end - t0
        self._reading = reading
        now = time.monotonic() - self._t0
        lost_for = self._loss.update(reading.valid, now)
        if self.stop_when_lost and lost_for > self.file.markers.lost_stop_after:
            raise MarkersLostStop(
                f"markers lost for {lost_for:.2f} s ({reading.why}); closed loop alone stops "
                f"after {self.file.markers.lost_stop_after:g} s ([markers] lost_stop_after)"
            )
        return Measurement(now, reading.position.copy(), bool(reading.valid))

    def send(self, cable_displacement: np.ndarray) -> None:
        """Clamp, write the goal positions, read the present positions (one period's bus work).

        On a bus that splits its read (`DynamixelBus`), the present positions logged are
        the answers to the previous send's request: the positions one period ago.
        """
        wanted = np.asarray(cable_displacement, dtype=np.float64).reshape(-1)
        if wanted.shape != (self.n_actuators,) or not np.isfinite(wanted).all():
            raise ValueError(f"cable command must be {self.n_actuators} finite numbers (m)")
        command = self.limits.clamp(wanted, self._command)
        # the next read waits for a frame from after this command: marked before the write,
        # as a robot that moves at once (an emulator) may show it before the write returns
        self.markers.mark()
        t0 = time.perf_counter()
        if getattr(self.bus, "read_pending", False):  # requested by the last send
            self._present = self._from_servo(self.bus.collect_present())
        t1 = time.perf_counter()
        self._in_flight = command  # a signal during the write: the servos may have it
        self.bus.write_goals(self._to_servo(command))
        self._command, self._in_flight = command, None
        t2 = time.perf_counter()
        if hasattr(self.bus, "request_present"):
            self.bus.request_present()  # answered while the next marker frame is awaited
        else:
            self._present = self._from_servo(self.bus.read_present())
        t3 = time.perf_counter()
        if self._read_end is not None:  # the period's work after its read
            self.frame_wait.book(t3 - self._read_end)
            self._read_end = None
        reading = self._reading
        self._step_log = {
            "bus_write_s": t2 - t1,
            "bus_read_s": (t1 - t0) + (t3 - t2),
            "bus_s": t3 - t0,
            "marker_age_s": None
            if reading is None or not np.isfinite(reading.age)
            else reading.age,
            "marker_frame": None if reading is None else reading.frame,
            "marker_valid": None if reading is None else bool(reading.valid),
            "marker_wait_s": self._waited,
            "marker_wait_limit_s": self._wait_limit,
            "marker_why": "" if reading is None else reading.why,
            "command_sent": [float(v) for v in command],
            "command_clamped": bool(np.any(np.abs(command - wanted) > 1e-12)),
            "present_delta": [float(v) for v in self._present],
        }

    @property
    def command_sent(self) -> np.ndarray:
        """The last command as sent (after the range and speed clamps), m."""
        return self._command.copy()

    # Servo units (the pressure channels' inputs are Pa on both sides).
    def _to_servo(self, command: np.ndarray) -> np.ndarray:
        nc = self.n_cables
        delta = np.asarray(command, dtype=np.float64)
        angle = self.settings.direction * delta[:nc] / self.settings.spool_radius  # rad
        if self.settings.backend == "serial-bridge":
            return np.concatenate([self._zero[:nc] + np.degrees(angle), delta[nc:]])
        return np.rint(self._zero + angle / (2.0 * np.pi) * self.settings.ticks_per_turn)

    def _from_servo(self, value: np.ndarray) -> np.ndarray:
        nc = self.n_cables
        value = np.asarray(value, dtype=np.float64)
        offset = value[:nc] - self._zero[:nc]
        if self.settings.backend == "serial-bridge":
            angle = np.radians(offset)
        else:
            angle = offset / self.settings.ticks_per_turn * 2.0 * np.pi
        cables = self.settings.direction * angle * self.settings.spool_radius
        return np.concatenate([cables, value[nc:]])

    # Life cycle.
    @property
    def origin(self) -> np.ndarray | None:
        """Where a marker-using run places its path: the first valid marker (scene frame)."""
        if not self.needs_markers or self.first_marker is None:
            return None
        return self.first_marker.position.copy()

    def check_start(self, model: Any) -> None:
        """Refuse a first marker farther than ``max_initial_error`` from the model's rest.

        Called by the runner once the model is built, before anything moves.
        """
        if not self.needs_markers or self.first_marker is None:
            return
        model.reset()
        rest = np.array(model.effector_position(), dtype=np.float64)
        distance = check_initial_error(self.first_marker.position, rest, self.file.markers)
        self.event("first marker", position=list(self.first_marker.position), distance=distance)

    def open(self) -> None:
        """Connect the markers, wait for the first valid one, then set up the servos.

        The marker stream comes first: a server that does not answer or a marker it does
        not carry is refused before any servo's torque goes on, and so is a marker-using
        run with no valid marker within ``first_frame_timeout`` (`NoMarkersError`). An
        exception meanwhile (Ctrl-C; SIGTERM too under ``softservo run``, which turns it
        into an interrupt) reaches `open_robot`, which switches torque off.
        """
        self.markers.open()
        if self.needs_markers:
            self.first_marker = wait_first_marker(self.markers, self.file.markers)
        present = self.bus.open()
        zero = self.settings.zero
        self._zero = present.astype(np.float64) if zero == "present" else np.array(zero, float)
        if self.settings.backend == "serial-bridge":
            self._zero = np.asarray(present, dtype=np.float64)
        self._command = self._from_servo(present)
        self._present = self._command.copy()
        deadline = time.monotonic() + FIRST_FRAME_WAIT_S
        while self.markers.read().frame < 0 and time.monotonic() < deadline:
            time.sleep(0.01)  # open loop: a first frame for the log, if one comes
        self._t0 = time.monotonic()
        self.opened = True
        self.event("opened", zero=[float(v) for v in self._zero], start_delta=list(self._command))

    def approach(self, command: np.ndarray) -> int:
        """Bring the inputs to ``command`` within the ranges at the speed limit, then hold.

        The controllers start from the command that takes the cables' slack up
        (``initial_command_mm``); a robot still at its zero would be a robot far from the
        model's state for the first periods (5 mm of cable on the Trunk: its loop diverged).
        One goal a period, no read; a signal meanwhile is met by `shutdown` as in a run.
        Returns the periods taken (0: already there).
        """
        target = self.cable_ranges.clamp(np.asarray(command, dtype=np.float64).reshape(-1))
        if np.max(np.abs(target - self._command), initial=0.0) <= 1e-12:
            return 0
        path = self.limits.path_to(self._command, target)
        tick = time.monotonic()
        for goal in path:
            self._in_flight = goal
            self.bus.write_goals(self._to_servo(goal))
            self._command, self._in_flight = goal, None
            tick += self.dt
            time.sleep(max(0.0, tick - time.monotonic()))
        time.sleep(APPROACH_HOLD_S)
        self.event("approach", command=[float(v) for v in target], periods=len(path))
        return len(path)

    def attach_log(self, folder: str | Path) -> None:
        """Write events to ``folder/hardware.jsonl`` from now on."""
        self._events = open(Path(folder) / EVENTS_FILE, "a")
        self.event("logging", **self.describe())

    def event(self, name: str, **fields: Any) -> None:
        """Append one event to the event log (if attached), flushed at once."""
        if self._events is None:
            return
        line = {"event": name, "wall_time": time.time(), **fields}
        self._events.write(json.dumps(line, default=float) + "\n")
        self._events.flush()

    def loop_warnings(self) -> list[str]:
        """Warnings about the loop's rate: the USB latency timer, the servos' return delays."""
        from softservo.hardware.latency_timer import latency_warning, read_latency_timer
        from softservo.hardware.return_delay import return_delay_warning

        timer = read_latency_timer(self.settings.port)
        self.latency_timer_ms = timer.ms
        warnings = [
            latency_warning(timer, self.dt),
            return_delay_warning(getattr(self.bus, "return_delays", {}), self.dt),
        ]
        return [w for w in warnings if w]

    def step_log(self) -> dict[str, Any]:
        """The last period's bus and marker timings, for the step log."""
        return dict(self._step_log)

    def describe(self) -> dict[str, Any]:
        """The robot file's settings, for run.json."""
        s = self.settings
        return {
            "robot_file": str(self.file.path),
            "backend": s.backend,
            "protocol": self.bus.protocol,
            "port": s.port,
            "ids": list(s.ids),
            "max_speed": s.max_speed if math.isfinite(s.max_speed) else None,  # strict JSON
            "pressure_channels": [
                {
                    "name": c.name,
                    "pressure_range_pa": list(c.pressure_range),
                    "max_rate": c.max_rate,
                }
                for c in s.cavities
            ],
            "markers": self.file.markers.source,
            "marker_address": self.file.markers.address,
            "marker": self.file.markers.marker,
            "natnet_version": getattr(self.markers, "natnet_version", None),
            "rate_hz": self.rate_hz,
            "latency_timer_ms": self.latency_timer_ms,
            "return_delay_time": {
                str(i): d for i, d in getattr(self.bus, "return_delays", {}).items()
            },
        }

    def marker_summary(self) -> dict[str, Any]:
        """The marker stream's counts, for the summary: frames received, packets skipped."""
        return {
            "marker_frames_received": getattr(self.markers, "frames_received", None),
            "marker_skipped_packets": getattr(self.markers, "skipped_packets", 0),
        }

    def shutdown(self, reason: str) -> dict[str, Any]:
        """Every cable back to 0 within the speed limit, then torque off; idempotent.

        Returns what was done: the reason, the return path's length, the final command,
        whether torque went off, and any bus error met on the way.
        """
        if self.shut_down is not None:
            return self.shut_down
        problems: list[str] = []
        steps = 0
        settled = False
        start = self._command.copy()
        last_read = None  # what the last period's read found, reported after the return
        if self.bus.is_open:
            try:
                self.bus.release()
                last_read = getattr(self.bus, "release_problem", None)
            except BusError as exc:  # the port is gone: nothing more reaches the servos
                problems.append(str(exc))
        if self.opened and self.bus.is_open and not problems:
            path = self.limits.path_to_zero(self._command)
            if self._in_flight is not None:  # cut short mid-write: from either goal, in speed
                path = [self._in_flight, *self.limits.path_to_zero(self._in_flight)]
            tick = time.monotonic()
            for command in path:
                try:
                    self.bus.write_goals(self._to_servo(command))
                    self._command = command
                    steps += 1
                except BusError as exc:
                    problems.append(str(exc))
                    break
                tick += self.dt
                time.sleep(max(0.0, tick - time.monotonic()))
            if not problems:
                settled = self._settle_at_zero()
        if last_read:
            problems.append(last_read)
        if self.bus.is_open:
            try:
                self.bus.torque_off()
            except BusError as exc:
                problems.append(str(exc))
        torque_off = not self.bus.torque_on
        restore = getattr(self.bus, "restore_modes", None)
        if torque_off and restore is not None and self.bus.is_open:
            problems += restore()  # the servos' operating mode as it was before the run
        try:
            self.bus.close()
        finally:
            if self.markers is not None:
                self.markers.close()
        problems = list(dict.fromkeys(problems))  # a lost port says so once
        self.shut_down = {
            "reason": reason,
            "return_steps": steps,
            "return_from": [float(v) for v in start],
            "final_command": [float(v) for v in self._command],
            "settled_at_zero": settled,
            "final_present": [float(v) for v in self._present],
            "torque_off": torque_off,
            "problems": problems,
        }
        self.event("shutdown", **self.shut_down)
        if self._events is not None:
            self._events.close()
            self._events = None
        return self.shut_down

    def _settle_at_zero(self) -> bool:
        """Hold the zero goal until the servos are there (2 ticks) or SETTLE_TIMEOUT_S passed."""
        tolerance = (
            2.0 * 2.0 * np.pi * self.settings.spool_radius / max(self.settings.ticks_per_turn, 1)
        )
        deadline = time.monotonic() + SETTLE_TIMEOUT_S
        zero_goal = self._to_servo(np.zeros(self.n_actuators))
        while True:
            try:
                self._present = self._from_servo(self.bus.read_present())
            except BusError:
                return False
            if np.max(np.abs(self._present)) <= tolerance:
                return True
            if time.monotonic() > deadline:
                return False
            try:
                self.bus.write_goals(zero_goal)
            except BusError:
                return False
            time.sleep(self.dt)

    def __enter__(self) -> HardwareRobot:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown("ended")


def open_robot(
    path: str | Path, scene: Scene, controller: str, rate_hz: float | None = None
) -> HardwareRobot:
    """Read a robot file, check it against the scene, and open its servos and markers.

    Parameters
    ----------
    path : str or Path
        The robot file.
    scene : Scene
        The scene of the run.
    controller : str
        The run's controller: ``"closed-loop"`` stops after ``lost_stop_after`` s lost.
    rate_hz : float, optional
        The control rate, in place of the file's ``[loop] rate_hz``.

    Raises
    ------
    RobotFileError
        A bad file, a cable count that does not match, a port that does not exist.
    BusError
        A servo that does not answer or reports an error at set-up (torque is then off).
    """
    robot_file = read_robot_file(path)
    if rate_hz is not None:
        if not (np.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"the control rate must be a finite number > 0 Hz, got {rate_hz}")
        robot_file = dataclasses.replace(robot_file, rate_hz=float(rate_hz))
    check_against_scene(robot_file, scene)
    if len(scene.effectors) != 1:
        raise ValueError(
            f"the robot file tracks one marker but scene {scene.name!r} has "
            f"{len(scene.effectors)} effectors"
        )
    if robot_file.actuators.backend == "dynamixel":
        from softservo.hardware.dynamixel import DynamixelBus

        bus: Any = DynamixelBus(robot_file.actuators)
    else:
        from softservo.hardware.serial_bridge import SerialBridge

        bus = SerialBridge(robot_file.actuators)
    markers = marker_source(robot_file.markers)
    robot = HardwareRobot(
        robot_file,
        scene,
        bus,
        markers,
        stop_when_lost=controller == "closed-loop",
        needs_markers=controller in MARKER_CONTROLLERS,
    )
    try:
        robot.open()
    except BaseException:
        robot.shutdown("set-up failed")
        raise
    return robot


def marker_source(settings: MarkerSettings) -> Any:
    """The marker source of a robot file's ``[markers]`` table, not yet opened.

    Returns
    -------
    ZmqMarkers or NatNetMarkers
        ``open()``, then ``read(wait_s)`` gives a `MarkerReading`; ``close()``.
    """
    if settings.source == "zmq":
        from softservo.hardware.markers_zmq import ZmqMarkers

        return ZmqMarkers(settings)
    from softservo.hardware.markers_natnet import NatNetMarkers

    return NatNetMarkers(settings)
