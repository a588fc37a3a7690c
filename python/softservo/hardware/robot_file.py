"""The robot file: which servos, which marker stream, which control rate (a real robot).

A TOML file read with the scene's checker (`softservo.toml_check`): unknown keys and bad
values are errors naming the file, the line and the key, and lengths are in the file's
``length_unit``. `read_robot_file` only reads; `check_against_scene` then checks it
against the scene (one servo per cable) and that the serial port exists, before anything
is opened or moved. The keys are listed in docs/hardware.md.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from softservo.scene import LENGTH_UNITS, Scene
from softservo.toml_check import SceneError, SourceText, TableReader

BACKENDS = ("dynamixel", "serial-bridge")
MARKER_SOURCES = ("zmq", "natnet")
TOP_KEYS = ("length_unit", "actuators", "markers", "loop")
ACTUATOR_KEYS = {
    "dynamixel": (
        "backend", "port", "baudrate", "ids", "spool_radius", "ticks_per_turn", "direction",
        "zero", "max_speed", "min_displacement", "max_displacement", "timeout_ms",
    ),
    "serial-bridge": (
        "backend", "port", "baudrate", "spool_radius", "direction", "max_speed",
        "min_displacement", "max_displacement", "header",
        "zero_angle_deg", "angle_range_deg", "byte_range", "cavity",
    ),
}  # fmt: skip
CAVITY_KEYS = ("name", "pressure_range", "max_rate", "max_pressure")
MARKER_KEYS = (
    "source", "address", "marker", "stale_after", "lost_stop_after", "new_frame_wait",
    "rotation_deg", "translation", "server", "version", "first_frame_timeout",
    "max_initial_error",
)  # fmt: skip


class RobotFileError(SceneError):
    """A robot file that cannot be used as written (names file, line and key)."""


@dataclass(frozen=True)
class CavityChannel:
    """One ``[[actuators.cavity]]``: a pressure channel of the serial bridge (Pa, Pa/s).

    Attributes
    ----------
    name : str
        The scene's cavity it drives (the channels are in the scene's ``[[cavity]]`` order).
    pressure_range : tuple of float
        The board's regulator pressure at the channel's lowest and highest code (Pa).
    max_rate : float
        Largest change of the pressure command (Pa/s).
    max_pressure : float
        Highest command (Pa; inf by default: the scene's ``max_pressure`` and the
        pressure range rule).
    """

    name: str
    pressure_range: tuple[float, float]
    max_rate: float
    max_pressure: float = float("inf")


@dataclass(frozen=True)
class ActuatorSettings:
    """The ``[actuators]`` table in SI units (m, m/s, ticks).

    Attributes
    ----------
    backend : str
        ``"dynamixel"`` or ``"serial-bridge"``.
    port : str
        Serial device.
    baudrate : int
        Bits per second.
    ids : tuple of int
        Dynamixel ids, one per cable in the scene's cable order (empty for serial-bridge).
    spool_radius : float
        Cable shortening per radian of a servo (m).
    ticks_per_turn : int
        Encoder ticks per turn (dynamixel).
    direction : numpy.ndarray
        +1 where increasing ticks (angle) pull the cable, -1 where they release it.
    zero : str or tuple of int
        ``"present"`` (the ticks read at start are delta = 0) or one tick count per cable.
    max_speed : float
        Largest cable speed (m/s).
    min_displacement : float
        Lowest command (m, <= 0): 0 by default, the cable never released past its start.
    max_displacement : float
        Highest command (m, > 0; inf by default: the scene's ``max_displacement`` rules).
        Both narrow the scene's cable ranges (`softservo.cable_ranges`): the tighter wins.
    timeout_ms : float
        Dynamixel: longest wait for a status packet (the SDK's own estimate if larger).
    header : int
        Serial-bridge packet header byte.
    zero_angle_deg : numpy.ndarray
        Serial-bridge: each servo's angle at delta = 0.
    angle_range_deg, byte_range : tuple of float
        Serial-bridge: angles mapped linearly onto byte values.
    cavities : tuple of CavityChannel
        Serial-bridge: the pressure channels, one per scene cavity, after the cables.
    """

    backend: str
    port: str
    baudrate: int
    ids: tuple[int, ...]
    spool_radius: float
    ticks_per_turn: int
    direction: np.ndarray
    zero: str | tuple[int, ...]
    max_speed: float
    min_displacement: float = 0.0
    timeout_ms: float = 0.0
    max_displacement: float = float("inf")
    header: int = 255
    zero_angle_deg: np.ndarray | None = None
    angle_range_deg: tuple[float, float] = (0.0, 180.0)
    byte_range: tuple[float, float] = (0.0, 180.0)
    cavities: tuple[CavityChannel, ...] = ()


@dataclass(frozen=True)
class MarkerSettings:
    """The ``[markers]`` table (SI units).

    Attributes
    ----------
    source : str
        ``"zmq"`` (softservo-track / softservo emulate) or ``"natnet"`` (OptiTrack Motive).
    address : str
        ZeroMQ endpoint, or NatNet ``host:port`` of the data stream.
    marker : str or int
        The effector's marker: a name, or an index into the frame's markers.
    stale_after : float
        Seconds without a fresh valid frame after which the markers count as lost.
    lost_stop_after : float
        Closed loop alone (no model to fall back on) stops after this long lost (s).
    rotation : numpy.ndarray
        (3, 3) rotation from the tracker's frame to the scene's.
    translation : numpy.ndarray
        (3,) translation (m): p_scene = rotation @ p_tracker + translation.
    new_frame_wait : float or None
        Longest wait (s) at a read for a frame that arrived after the last command; None:
        half the control period (`HardwareRobot`).
    server : str or None
        NatNet: Motive's command channel ``host:port``; None: not asked (then ``version``
        is given and ``marker`` is a numeric id).
    natnet_version : str
        NatNet: ``"auto"`` (asked of the server) or the version of the frames, e.g. ``"4.1"``.
    first_frame_timeout : float
        A marker-using run waits this long (s) for its first valid marker, else refuses.
    max_initial_error : float
        A marker-using run refuses a first marker farther than this (m) from the model's
        rest effector (`softservo.hardware.first_marker`).
    """

    source: str
    address: str
    marker: str | int
    stale_after: float
    lost_stop_after: float
    rotation: np.ndarray
    translation: np.ndarray
    new_frame_wait: float | None = None
    server: str | None = None
    natnet_version: str = "auto"
    first_frame_timeout: float = 5.0
    max_initial_error: float = 0.01

    def to_scene(self, point: np.ndarray) -> np.ndarray:
        """A tracker-frame point (m) in the scene's frame."""
        return self.rotation @ np.asarray(point, dtype=np.float64) + self.translation


@dataclass(frozen=True)
class RobotFile:
    """A robot file read (`read_robot_file`).

    Attributes
    ----------
    path : Path
        The file.
    actuators : ActuatorSettings
        Servos and bus.
    markers : MarkerSettings
        Marker stream.
    rate_hz : float
        Control rate of the real-time loop (``[loop] rate_hz``).
    """

    path: Path
    actuators: ActuatorSettings
    markers: MarkerSettings
    rate_hz: float

    @property
    def n_cables(self) -> int:
        """Cables the file drives."""
        return int(self.actuators.direction.size)

    @property
    def n_cavities(self) -> int:
        """Pressure channels the file drives (``[[actuators.cavity]]``)."""
        return len(self.actuators.cavities)


def _load_toml(path: str | Path) -> tuple[Path, dict[str, Any], SourceText]:
    """The robot file's TOML and its text (for line numbers); one reader for every caller."""
    path = Path(path)
    if not path.is_file():
        what = "is a folder, not a file" if path.is_dir() else "not found"
        raise FileNotFoundError(f"robot file {str(path)!r} {what}")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise RobotFileError(f"{path}: not valid TOML: {err}") from None
    return path, data, SourceText(path, text)


def read_robot_file(path: str | Path) -> RobotFile:
    """Read and check a robot file (keys, types, units); nothing is opened.

    Raises
    ------
    RobotFileError
        Naming the file, the line and the key.
    FileNotFoundError
        When the file does not exist.
    """
    path, data, source = _load_toml(path)
    try:
        top = TableReader(data, "", source)
        top.reject_unknown(TOP_KEYS)
        scale = LENGTH_UNITS[top.string("length_unit", "m", choices=tuple(LENGTH_UNITS))]
        for required in ("actuators", "markers", "loop"):
            if required not in data:
                raise source.error("", None, f"missing table [{required}]")
        actuators = _read_actuators(TableReader(data["actuators"], "actuators", source), scale)
        markers = _read_markers(TableReader(data["markers"], "markers", source), scale)
        loop = TableReader(data["loop"], "loop", source)
        loop.reject_unknown(("rate_hz",))
        rate_hz = loop.number("rate_hz", positive=True)
    except SceneError as err:
        raise RobotFileError(str(err)) from None
    return RobotFile(path, actuators, markers, rate_hz)


def _int_list(t: TableReader, key: str, minimum: int, maximum: int) -> tuple[int, ...]:
    value = t.table.get(key)
    ok = (
        isinstance(value, list)
        and value
        and all(
            isinstance(v, int) and not isinstance(v, bool) and minimum <= v <= maximum
            for v in value
        )
    )
    if not ok:
        raise t.error(key, f"{t.label(key)} must be a list of integers in [{minimum}, {maximum}]")
    assert isinstance(value, list)  # ok says so
    return tuple(value)


def _direction(t: TableReader, n: int | None) -> np.ndarray:
    value = t.table.get("direction")
    if value is None:
        if n is None:
            raise t.error(None, f"missing key {t.label('direction')!r}")
        return np.ones(n)
    if not (isinstance(value, list) and value and all(v in (1, -1) for v in value)):
        raise t.error("direction", f"{t.label('direction')} must be a list of 1 or -1")
    if n is not None and len(value) != n:
        raise t.error(
            "direction", f"{t.label('direction')} has {len(value)} entries but ids has {n}"
        )
    return np.array(value, dtype=np.float64)


def _read_actuators(t: TableReader, scale: float) -> ActuatorSettings:
    backend = t.string("backend", choices=BACKENDS)
    if backend == "dynamixel" and t.has("cavity"):
        raise t.source.error(
            "actuators.cavity",
            None,
            '[[actuators.cavity]] applies to backend = "serial-bridge" only: Dynamixel servos '
            "do not drive pressure regulators",
            0,
        )
    t.reject_unknown(ACTUATOR_KEYS[backend])
    cavities = _read_cavity_channels(t) if backend == "serial-bridge" else ()
    # a bridge with only pressure channels has no cable: no spool, no cable speed
    cables = backend == "dynamixel" or t.has("direction") or not cavities
    port = t.string("port")
    baudrate = t.integer("baudrate", 1000000 if backend == "dynamixel" else 115200, minimum=1)
    spool = t.number("spool_radius", positive=True) * scale if cables else 1.0
    max_speed = t.number("max_speed", positive=True) * scale if cables else float("inf")
    if cables and not np.isfinite(max_speed):
        raise t.error("max_speed", f"{t.label('max_speed')} must be finite")
    lowest = t.number("min_displacement", 0.0) * scale
    if not (np.isfinite(lowest) and lowest <= 0):
        raise t.error("min_displacement", f"{t.label('min_displacement')} must be <= 0")
    highest = (
        t.number("max_displacement", positive=True) * scale
        if t.has("max_displacement")
        else float("inf")
    )
    common = (backend, port, baudrate, spool, max_speed, lowest, highest)
    if backend == "dynamixel":
        return _read_dynamixel(t, *common)
    return _read_bridge(t, common, cavities, cables)


def _read_dynamixel(
    t: TableReader, backend: str, port: str, baudrate: int, spool: float, max_speed: float,
    lowest: float, highest: float,
) -> ActuatorSettings:  # fmt: skip
    ids = _int_list(t, "ids", 0, 252)
    if len(set(ids)) != len(ids):
        raise t.error("ids", f"{t.label('ids')} lists an id twice: {list(ids)}")
    direction = _direction(t, len(ids))
    zero_raw = t.table.get("zero", "present")
    if zero_raw == "present":
        zero: str | tuple[int, ...] = "present"
    elif isinstance(zero_raw, list):
        zero = _int_list(t, "zero", -(2**31), 2**31 - 1)
        if len(zero) != len(ids):
            raise t.error("zero", f"{t.label('zero')} has {len(zero)} entries, ids {len(ids)}")
    else:
        raise t.error("zero", f'{t.label("zero")} must be "present" or a list of ticks')
    return ActuatorSettings(
        backend, port, baudrate, ids, spool, t.integer("ticks_per_turn", 4096, minimum=1),
        direction, zero, max_speed, lowest, t.number("timeout_ms", 0.0),
        max_displacement=highest,
    )  # fmt: skip


def _read_bridge(
    t: TableReader, common: tuple[Any, ...], cavities: tuple[CavityChannel, ...], cables: bool
) -> ActuatorSettings:
    backend, port, baudrate, spool, max_speed, lowest, highest = common
    direction = _direction(t, None) if cables else np.zeros(0)
    n = direction.size
    header = t.integer("header", 255, minimum=1)
    if header > 255:
        raise t.error("header", f"{t.label('header')} must be a byte (<= 255), got {header}")
    if cavities and header < 128:
        raise t.error(
            "header",
            f"{t.label('header')} must be >= 128 with pressure channels (their bytes take "
            f"values 0..127), got {header}",
        )
    angles = t.vector("angle_range_deg", 2, default=[0.0, 180.0])
    byte_range = t.vector("byte_range", 2, default=[0.0, 180.0])
    if not angles[1] > angles[0]:
        raise t.error("angle_range_deg", f"{t.label('angle_range_deg')} must be [low, high]")
    if not (0 <= byte_range[0] < byte_range[1] <= header - 1):
        raise t.error(
            "byte_range", f"{t.label('byte_range')} must be [low, high] within 0..{header - 1}"
        )
    zero_angle = t.vector("zero_angle_deg", n, default=[float(angles[0])] * n)
    return ActuatorSettings(
        backend, port, baudrate, (), spool, 0, direction, "present", max_speed,
        min_displacement=lowest,
        max_displacement=highest,
        header=header,
        zero_angle_deg=zero_angle,
        angle_range_deg=(float(angles[0]), float(angles[1])),
        byte_range=(float(byte_range[0]), float(byte_range[1])),
        cavities=cavities,
    )  # fmt: skip


def _read_cavity_channels(t: TableReader) -> tuple[CavityChannel, ...]:
    """``[[actuators.cavity]]``: the bridge's pressure channels (Pa, Pa/s: not lengths)."""
    raw = t.table.get("cavity", [])
    if not isinstance(raw, list):
        raise t.error(
            "cavity", "pressure channels must be an array of tables: [[actuators.cavity]]"
        )
    out: list[CavityChannel] = []
    for i, table in enumerate(raw):
        c = TableReader(table, "actuators.cavity", t.source, index=i)
        c.reject_unknown(CAVITY_KEYS)
        name = c.string("name")
        if name in [o.name for o in out]:
            raise c.error("name", f"{c.label('name')} {name!r} is given twice")
        lo, hi = c.vector("pressure_range", 2)
        if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
            raise c.error("pressure_range", f"{c.label('pressure_range')} must be [low, high] Pa")
        if lo > 0.0:  # the shutdown vents every channel to 0 Pa: it must be a code
            raise c.error(
                "pressure_range",
                f"{c.label('pressure_range')} must include 0 Pa (low <= 0, got {lo:g}): a "
                "channel is vented to 0 Pa at every stop",
            )
        rate = c.number("max_rate", positive=True)
        if not np.isfinite(rate):
            raise c.error("max_rate", f"{c.label('max_rate')} must be finite (Pa/s)")
        top = c.number("max_pressure", positive=True) if c.has("max_pressure") else float("inf")
        out.append(CavityChannel(name, (float(lo), float(hi)), float(rate), float(top)))
    return tuple(out)


def _read_markers(t: TableReader, scale: float) -> MarkerSettings:
    t.reject_unknown(MARKER_KEYS)
    source = t.string("source", choices=MARKER_SOURCES)
    default_address = "tcp://127.0.0.1:5555" if source == "zmq" else "127.0.0.1:1511"
    address = t.string("address", default_address)
    if source == "natnet" and "marker" not in t.table:
        raise t.error(
            None, f'missing key {t.label("marker")!r}: one of Motive\'s names, e.g. "RigidBody"'
        )
    raw_marker = t.table.get("marker", 0)
    if isinstance(raw_marker, bool) or not isinstance(raw_marker, str | int):
        raise t.error("marker", f"{t.label('marker')} must be a marker name or an index")
    if isinstance(raw_marker, int) and raw_marker < 0:
        raise t.error("marker", f"{t.label('marker')} must be an index >= 0")
    rotation = Rotation.from_euler(
        "xyz", t.vector("rotation_deg", default=[0.0, 0.0, 0.0]), degrees=True
    ).as_matrix()
    server, version = _natnet_keys(t, source, address, raw_marker)
    return MarkerSettings(
        source=source,
        address=address,
        marker=raw_marker,
        server=server,
        natnet_version=version,
        stale_after=t.number("stale_after", 0.05, positive=True),
        lost_stop_after=t.number("lost_stop_after", 0.5, positive=True),
        new_frame_wait=_new_frame_wait(t),
        rotation=rotation,
        translation=t.vector("translation", default=[0.0, 0.0, 0.0]) * scale,
        first_frame_timeout=t.number("first_frame_timeout", 5.0, positive=True),
        max_initial_error=t.number("max_initial_error", 10.0e-3 / scale, positive=True) * scale,
    )


def _natnet_keys(
    t: TableReader, source: str, address: str, marker: str | int
) -> tuple[str | None, str]:
    """``server`` (default: port 1510 on the data host) and ``version`` (default auto)."""
    if source != "natnet":
        for key in ("server", "version"):
            if key in t.table:
                raise t.error(key, f'{t.label(key)} applies to source = "natnet" only')
        return None, "auto"
    version = t.string("version", "auto")
    if version != "auto":
        from softservo.hardware.natnet_wire import parse_version

        try:
            parse_version(version)
        except ValueError as exc:
            raise t.error("version", f"{t.label('version')}: {exc}") from None
    _host_port(t, "address", address, port_optional=False)
    host = address.rpartition(":")[0]
    multicast = host.split(".")[0].isdigit() and 224 <= int(host.split(".")[0]) <= 239
    default = None if multicast or host in ("", "0.0.0.0") else f"{host}:1510"
    server = t.string("server", default or "") or None
    if server is not None:
        _host_port(t, "server", server, port_optional=True)
    if server is None and (version == "auto" or isinstance(marker, str)):
        raise t.error(
            None,
            f"{t.label('server')} (Motive's command channel, host:port) is needed with data "
            f'address {address!r}: version = "auto" and marker names are asked of it',
        )
    return server, version


def _host_port(t: TableReader, key: str, value: str, port_optional: bool) -> None:
    """NatNet addresses are ``host:port`` (``server`` may leave out Motive's port 1510)."""
    host, colon, port = value.rpartition(":")
    if not colon and port_optional and value:
        return
    if not (colon and host and port.isdigit() and 0 < int(port) < 65536):
        raise t.error(key, f"{t.label(key)} must be host:port (e.g. 10.0.0.5:1511), got {value!r}")


def read_marker_settings(path: str | Path) -> MarkerSettings:
    """Read only the ``[markers]`` table (and ``length_unit``) of a robot file.

    Raises
    ------
    RobotFileError
        Naming the file, the line and the key.
    FileNotFoundError
        When the file does not exist.
    """
    path, data, source = _load_toml(path)
    try:
        top = TableReader(data, "", source)
        scale = LENGTH_UNITS[top.string("length_unit", "m", choices=tuple(LENGTH_UNITS))]
        if "markers" not in data:
            raise source.error("", None, "missing table [markers]")
        return _read_markers(TableReader(data["markers"], "markers", source), scale)
    except SceneError as err:
        raise RobotFileError(str(err)) from None


def _new_frame_wait(t: TableReader) -> float | None:
    if "new_frame_wait" not in t.table:
        return None
    wait = t.number("new_frame_wait")
    if wait < 0:
        raise t.error("new_frame_wait", f"{t.label('new_frame_wait')} must be >= 0, got {wait}")
    return wait


def check_against_scene(robot: RobotFile, scene: Scene) -> None:
    """Check the file fits the scene and its port exists (before anything is opened).

    Raises
    ------
    RobotFileError
        A cable count that differs from the scene's, pressure channels that are not the
        scene's cavities, or a serial port that does not exist.
    """
    _check_cavities(robot, scene)
    n_scene = len(scene.cables)
    if robot.n_cables != n_scene:
        what = "ids" if robot.actuators.backend == "dynamixel" else "direction"
        source = SourceText(robot.path, robot.path.read_text())
        raise RobotFileError(
            str(
                source.error(
                    "actuators",
                    what,
                    f"[actuators] {what} has {robot.n_cables} entries but scene "
                    f"{scene.name!r} has {n_scene} cables "
                    f"({', '.join(c.name for c in scene.cables)})",
                )
            )
        )
    port = Path(robot.actuators.port)
    if not port.exists():
        source = SourceText(robot.path, robot.path.read_text())
        raise RobotFileError(
            str(source.error("actuators", "port", f"[actuators] port {str(port)!r} does not exist"))
        )


def _check_cavities(robot: RobotFile, scene: Scene) -> None:
    """One pressure channel per scene cavity, by name and in order, each pressure-controlled."""
    source = SourceText(robot.path, robot.path.read_text())
    wanted = [c.name for c in scene.cavities]
    if wanted and robot.actuators.backend == "dynamixel":
        raise RobotFileError(
            str(
                source.error(
                    "actuators",
                    "backend",
                    f"scene {scene.name!r} has pressure cavities ({', '.join(wanted)}): the "
                    'Dynamixel backend drives cables only; use backend = "serial-bridge" '
                    "with one [[actuators.cavity]] per cavity (docs/hardware.md)",
                )
            )
        )
    given = [c.name for c in robot.actuators.cavities]
    if given != wanted:
        where, key = ("actuators.cavity", "name") if given else ("actuators", None)
        raise RobotFileError(
            str(
                source.error(
                    where,
                    key,
                    f"[[actuators.cavity]] names {given} are not scene {scene.name!r}'s "
                    f"cavities in order: {wanted}",
                    0 if given else None,
                )
            )
        )
    for c in scene.cavities:
        if c.control != "pressure":
            raise RobotFileError(
                str(
                    source.error(
                        "actuators.cavity",
                        "name",
                        f"cavity {c.name!r} is volume-controlled: the serial bridge carries "
                        "pressures only",
                        wanted.index(c.name),
                    )
                )
            )
