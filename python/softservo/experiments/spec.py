"""What an experiment is: the controller, its gains, the path, the loss schedule, the robot.

`ExperimentSpec` is the one definition of a run, whoever builds it (the command line, a
campaign file's grid point, a scene's ``[control]`` table through `for_scene`, Python):
frozen, checked when built, recorded in the run's ``run.json``. `parse_loss` reads a loss
schedule written as text. Loss intervals are half-open ranges of read steps: ``100:120``
means the markers are not seen when the loop reads at steps k = 100, ..., 119.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from softservo.control import CONTROLLERS, ControllerConfig
from softservo.errors import SettingError
from softservo.experiments.model_order import MODEL_ORDERS
from softservo.scene import Scene

#: The paper's loss schedule (section V): markers lost at steps 100-120, 180-220, 350-600.
PAPER_LOSS: tuple[tuple[int, int], ...] = ((100, 120), (180, 220), (350, 600))
ALLOCATIONS = ("pinv", "qp", "auto")
#: Slowest paced rate: below it a run would wait hours for its next step.
MIN_REALTIME_HZ = 0.1
SENSORS = ("ideal", "camera")

_INTERVAL = re.compile(r"^\s*(\d+)\s*:\s*(\d+)\s*$")


def parse_loss(text: str) -> tuple[tuple[int, int], ...]:
    """Parse ``"100:120,180:220"`` into ((100, 120), (180, 220)); ``""`` or ``"none"`` is ().

    Raises
    ------
    SettingError
        Of key ``loss``, naming the malformed interval, e.g. ``'100-'`` or ``'120:100'``.

    Examples
    --------
    >>> parse_loss("100:120, 350:600")
    ((100, 120), (350, 600))
    >>> parse_loss("none")
    ()
    """
    text = text.strip()
    if text.lower() in ("", "none"):
        return ()
    out = []
    for part in text.split(","):
        match = _INTERVAL.match(part)
        if match is None:
            raise SettingError(
                "loss",
                f"interval {part.strip()!r} is not START:STOP with whole step numbers "
                "(e.g. 100:120,350:600)",
            )
        start, stop = int(match.group(1)), int(match.group(2))
        if stop <= start:
            raise SettingError("loss", f"interval {part.strip()!r}: STOP must be > START")
        out.append((start, stop))
    out.sort()
    for (a0, b0), (a1, b1) in itertools.pairwise(out):
        if a1 < b0:
            raise SettingError("loss", f"intervals {a0}:{b0} and {a1}:{b1} overlap")
    return tuple(out)


def format_loss(loss: tuple[tuple[int, int], ...]) -> str:
    """A schedule as `parse_loss` reads it (``"none"`` when empty)."""
    return ",".join(f"{a}:{b}" for a, b in loss) or "none"


#: The paper's circle radius (m), the path size of a scene that sets no ``[control] radius``.
DEFAULT_RADIUS = 0.015
#: Path kinds of `TrajectorySpec` (``softservo run --path``); any other value is a CSV file.
PATH_KINDS = ("circle", "line", "figure8", "excite", "point")
#: Fewest steps per period of the excitation (four per turn of its fastest term).
MIN_EXCITE_PERIOD = 12


@dataclass(frozen=True)
class TrajectorySpec:
    """The desired path: a circle (the paper's), line, figure-eight, excitation, point or CSV.

    Attributes
    ----------
    radius : float or None
        Size (m): the circle's radius, the figure-eight's and the excitation's half-width, the
        line's half-length;
        None: the scene's ``[control] radius``, else `DEFAULT_RADIUS` (the paper's 15 mm
        circle). `for_scene` fills it in.
    period_steps : int
        Steps per revolution, eight, excitation or back-and-forth traverse (the paper: 191).
    lift : float or None
        Offset of the centre from the settled effector against gravity (m); None picks the
        lowest of 0, 5, 10, ... mm at which the path passes the check
        (`softservo.experiments.circle.default_circle`). Ignored when ``centre`` is given.
    min_tension : float
        Tension (N) every cable must keep on the path under the pseudo-inverse allocation.
    approach_steps : int
        Steps of the straight approach from the settled effector to the path's start.
    kind : str
        One of `PATH_KINDS` ("excite": a 3-D Lissajous curve made for identification,
        `softservo.control.Excitation`, in the plane and along its normal), or the path of
        a CSV file of waypoints (columns x, y, z in mm, one row per step; see
        `softservo.control.Waypoints.from_csv`), taken as is.
    plane : {"xy", "yz", "xz"} or None
        Plane of the path; None: the scene's ``[control] plane``, else the plane across
        gravity (xy for the Diamond).
    normal : tuple of float or None
        The plane's normal instead of ``plane``.
    centre : tuple of float or None
        The path's centre (m, world frame); None: the settled effector plus ``lift``.
    axes : tuple of int or None
        Entries of the effector vector servoed; None: the scene's ``[control] axes`` (all by
        default).
    """

    radius: float | None = None
    period_steps: int = 191
    lift: float | None = None
    min_tension: float = 0.1
    approach_steps: int = 20
    kind: str = "circle"
    plane: str | None = None
    normal: tuple[float, float, float] | None = None
    centre: tuple[float, float, float] | None = None
    axes: tuple[int, ...] | None = None

    def __post_init__(self) -> None:
        if self.radius is not None and not self.radius > 0:
            raise ValueError(f"radius must be > 0, got {self.radius:g}")
        if self.period_steps < 2:
            raise ValueError(f"period_steps must be >= 2, got {self.period_steps}")
        if self.kind == "figure8" and self.period_steps < 4:
            raise ValueError(f"a figure-eight needs period_steps >= 4, got {self.period_steps}")
        if self.kind == "excite" and self.period_steps < MIN_EXCITE_PERIOD:
            raise ValueError(
                f"the excitation needs period_steps >= {MIN_EXCITE_PERIOD}, got {self.period_steps}"
            )
        if self.approach_steps < 1:
            raise ValueError(f"approach_steps must be >= 1, got {self.approach_steps}")
        if self.min_tension < 0:
            raise ValueError(f"min_tension must be >= 0, got {self.min_tension:g}")
        if self.plane is not None and self.plane not in ("xy", "yz", "xz"):
            raise ValueError(f"plane must be xy, yz or xz, got {self.plane!r}")
        if self.normal is not None and (
            len(self.normal) != 3 or not any(abs(float(c)) > 0 for c in self.normal)
        ):
            raise ValueError(f"normal must be a non-zero 3-vector, got {self.normal!r}")
        if self.centre is not None and len(self.centre) != 3:
            raise ValueError(f"centre must be a 3-vector, got {self.centre!r}")

    @property
    def is_file(self) -> bool:
        """Whether the path is a CSV file of waypoints."""
        return self.kind not in PATH_KINDS

    @property
    def size(self) -> float:
        """The radius (m), `DEFAULT_RADIUS` when none is set."""
        return DEFAULT_RADIUS if self.radius is None else float(self.radius)

    def for_scene(self, scene: Scene | None) -> TrajectorySpec:
        """Return the path with the scene's defaults (``[control] radius``, ``plane``, ``lift``).

        Examples
        --------
        >>> from softservo import find_scene
        >>> spec = TrajectorySpec().for_scene(find_scene("diamond"))
        >>> spec.radius, spec.plane
        (0.015, None)
        """
        radius = self.radius
        if radius is None:
            radius = (scene.control_radius if scene is not None else None) or DEFAULT_RADIUS
        plane = self.plane
        if plane is None and self.normal is None and scene is not None:
            plane = scene.control_plane
        lift = self.lift
        if lift is None and self.centre is None and scene is not None:
            lift = scene.control_lift
        return replace(self, radius=float(radius), plane=plane, lift=lift)


@dataclass(frozen=True)
class ExperimentSpec:
    """Every setting of one servo run: controller, path, gains, loss, sensor, rate, model, robot.

    Attributes
    ----------
    controller : {"open-loop", "closed-loop", "switched"}
        Which controller (`softservo.control.make_controller`).
    steps : int
        Control periods to run.
    config : ControllerConfig
        Gains and options (the paper's law by default).
    loss : tuple of (int, int)
        Half-open read-step intervals without markers (see `parse_loss`).
    sensor : {"ideal", "camera"}
        The simulated robot's sensor.
    seed : int
        Seed of the sensor noise.
    allocation : {"pinv", "qp", "auto"} or None
        Eq. (11)'s pseudo-inverse, the QP that keeps cables taut within the scene's limits, or
        "auto": the pseudo-inverse where its path check passes, else the QP
        (`softservo.experiments.allocation_choice`); None: the scene's ``[control]
        allocation``, else "auto".
    trajectory : TrajectorySpec
        The path (the paper's circle by default).
    settle_steps : int or None
        Metrics skip steps k < settle_steps (the start-up); None: approach + 20 steps.
    realtime_hz : float or None
        Pace the loop at this wall-clock rate (`softservo.experiments.realtime`).
    plant_overrides : dict
        ``{"plant": {...}, "sensor": {...}}`` replacing the scene's tables for the simulated
        robot (`softservo.experiments.plant_factory.build_plant`).
    model_order : {"auto", "reduced", "full"}
        Which model the controllers run (`softservo.experiments.model_order.choose_model`):
        with ``"auto"`` a run on hardware takes the reduced model when a basis matching the
        scene exists, a simulated run the scene's own ``[reduction]`` table decides.
    model_file : Path or None
        The controllers' model from this scene file (``softservo identify``'s) instead of
        the scene's; its own ``[reduction]`` table decides its order. The simulated robot
        stays the scene's.
    robot_file : Path or None
        Drive the hardware this robot file describes (docs/hardware.md) instead of the
        simulated robot; None: the scene's simulated robot (sensor, seed, loss and
        ``plant_overrides`` apply to it alone).
    rate_hz : float or None
        With ``robot_file``: the control rate, in place of the file's ``[loop] rate_hz``.
    out : Path or None
        The run folder (``run_experiment``'s ``out`` argument, when given, takes its place).
    """

    controller: str = "closed-loop"
    steps: int = 700
    config: ControllerConfig = field(default_factory=ControllerConfig)
    loss: tuple[tuple[int, int], ...] = ()
    sensor: str = "ideal"
    seed: int = 0
    allocation: str | None = None
    trajectory: TrajectorySpec = field(default_factory=TrajectorySpec)
    settle_steps: int | None = None
    realtime_hz: float | None = None
    plant_overrides: dict[str, Any] = field(default_factory=dict)
    model_order: str = "auto"
    model_file: Path | None = None
    robot_file: Path | None = None
    rate_hz: float | None = None
    out: Path | None = None

    def __post_init__(self) -> None:
        self._check_settings()
        self._check_robot()

    def _check_settings(self) -> None:
        if self.controller not in CONTROLLERS:
            raise ValueError(
                f"controller must be one of {sorted(CONTROLLERS)}, got {self.controller!r}"
            )
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 1:
            raise ValueError(f"steps must be an integer > 0, got {self.steps!r}")
        if self.sensor not in SENSORS:
            raise ValueError(f"sensor must be one of {SENSORS}, got {self.sensor!r}")
        if self.allocation is not None and self.allocation not in ALLOCATIONS:
            raise ValueError(f"allocation must be one of {ALLOCATIONS}, got {self.allocation!r}")
        if self.settle_steps is not None and self.settle_steps < 0:
            raise ValueError(f"settle_steps must be >= 0, got {self.settle_steps}")
        if self.realtime_hz is not None and not MIN_REALTIME_HZ <= self.realtime_hz < math.inf:
            raise ValueError(
                f"realtime_hz must be a rate of at least {MIN_REALTIME_HZ:g} Hz (a step every "
                f"{1 / MIN_REALTIME_HZ:g} s), got {self.realtime_hz:g}"
            )

    def _check_robot(self) -> None:
        """The robot and model keys: each one that applies, and only where it applies."""
        for name in ("model_file", "robot_file", "out"):
            value = getattr(self, name)
            if value is not None and not isinstance(value, Path):
                object.__setattr__(self, name, Path(value))  # a str is taken as a path
        if self.model_order not in MODEL_ORDERS:
            raise SettingError(
                "model_order", f"must be one of {MODEL_ORDERS}, got {self.model_order!r}"
            )
        if self.model_file is not None and self.model_order != "auto":
            raise SettingError(
                ("model_order", "model_file"),
                f"{{model_order}} {self.model_order} chooses among the scene's models; with "
                "{model_file} the controllers run that file's (its own [reduction] table decides)",
            )
        if self.rate_hz is not None:
            if self.robot_file is None:
                raise SettingError(
                    ("rate_hz", "robot_file", "realtime_hz"),
                    "sets the control rate of a {robot_file} run ({realtime_hz} paces the "
                    "simulated robot)",
                )
            if not 0 < self.rate_hz < math.inf:
                raise SettingError("rate_hz", f"must be a finite rate > 0 Hz, got {self.rate_hz:g}")
        if self.robot_file is not None and self.loss:
            raise SettingError(
                ("loss", "robot_file"),
                "schedules the simulated robot's marker loss; with {robot_file} the markers are "
                "the tracker's (leave {loss} out)",
            )

    @property
    def on_hardware(self) -> bool:
        """Whether the run drives the robot of ``robot_file``."""
        return self.robot_file is not None

    def for_scene(self, scene: Scene) -> ExperimentSpec:
        """The spec with the scene's ``[control]`` defaults filled in where it leaves them open.

        The allocation (``[control] allocation``, else ``"auto"``), the loss mode where the
        controller's is not set (``[control] loss_mode``), the servoed axes
        (``[control] axes``; empty: all) and the path's size, plane and lift
        (`TrajectorySpec.for_scene`).

        Examples
        --------
        >>> from softservo import find_scene
        >>> spec = ExperimentSpec().for_scene(find_scene("diamond"))
        >>> spec.allocation, spec.trajectory.radius, spec.trajectory.axes
        ('auto', 0.015, ())
        """
        path = self.trajectory.for_scene(scene)
        if path.axes is None:
            path = replace(path, axes=tuple(scene.control_axes))
        allocation = self.allocation or scene.control_allocation or "auto"
        config = self.config
        if config.loss_mode is None and scene.control_loss_mode:
            config = replace(config, loss_mode=scene.control_loss_mode)
        return replace(self, allocation=allocation, trajectory=path, config=config)

    @property
    def metric_start(self) -> int:
        """First step k counted by the metrics."""
        if self.settle_steps is not None:
            return self.settle_steps
        return self.trajectory.approach_steps + 20

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready settings (for the run's ``run.json``)."""
        out = asdict(self)
        out["config"] = self.config.to_dict()
        out["loss"] = [list(x) for x in self.loss]
        out["metric_start"] = self.metric_start
        for name in ("model_file", "robot_file", "out"):
            out[name] = None if out[name] is None else str(out[name])
        return out
