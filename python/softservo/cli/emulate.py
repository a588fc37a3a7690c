"""``softservo emulate``: the scene's simulated robot behind emulated servos and cameras.

Opens a pseudo-terminal with Dynamixel Protocol 2.0 servos on it (one per cable), or, for a
scene with pressure cavities, a serial-bridge board with a pressure channel per cavity
(`softservo.emulator.bridge_robot`), binds a ZeroMQ publisher of the sensor's markers,
writes a robot file that drives both, prints the device path and serves until Ctrl-C or
SIGTERM. In another terminal: ``softservo run SCENE --robot emulated.toml``.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from softservo.cli.common import (
    CliError,
    from_options,
    non_negative_int,
    positive_float,
    positive_int,
)
from softservo.cli.run import offset_mm

if TYPE_CHECKING:
    from softservo.scene import Scene

#: Highest Dynamixel servo id (253 and up are reserved, 254 is the broadcast id).
MAX_SERVO_ID = 252


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``softservo emulate``."""
    parser.add_argument("scene", help="built-in name (diamond) or a .toml scene file")
    parser.add_argument(
        "--serial",
        default="auto",
        metavar="PATH_OR_AUTO",
        help="auto: a new pty (its path is printed); PATH: also a link to it at PATH",
    )
    parser.add_argument(
        "--publish",
        default="tcp://127.0.0.1:5555",
        metavar="ADDRESS",
        help="ZeroMQ endpoint the markers are published on (tcp://127.0.0.1:5555)",
    )
    parser.add_argument("--rate", type=positive_float, default=15.0, help="control rate, Hz (15)")
    _add_plant_arguments(parser)
    _add_marker_arguments(parser)
    parser.add_argument(
        "--robot-file",
        type=Path,
        default=Path("emulated.toml"),
        help="robot file to write for softservo run --robot (emulated.toml)",
    )
    _add_fault_arguments(parser)
    parser.add_argument(
        "--record", type=Path, default=None, help="JSON lines of every write on the bus"
    )


def _add_plant_arguments(parser: argparse.ArgumentParser) -> None:
    """Which robot moves behind the servos: simulated, the model itself, or linear."""
    parser.add_argument(
        "--sensor",
        choices=("ideal", "camera"),
        default="camera",
        help="the simulated robot's sensor: virtual cameras tracked (camera) or markers "
        "plus noise (ideal)",
    )
    parser.add_argument(
        "--full-plant",
        action="store_true",
        help="the simulated robot on the scene's [plant] mesh as written (the Diamond's fine "
        "mesh: slower than real time on a small machine); default: on the model's mesh, "
        "every other difference from the model kept",
    )
    parser.add_argument(
        "--exact",
        action="store_true",
        help="the robot is the controller's own model (the reduced one when a basis matches "
        "the scene), moved at once, without noise: fast enough for a loop at the tracker's rate",
    )
    parser.add_argument(
        "--plant",
        choices=("simulated", "linear"),
        default="simulated",
        help="simulated: the scene's simulated robot; linear: the model's rest + J δ "
        "(no FEM solve per period; its robot file keeps the default min_displacement 0)",
    )
    parser.add_argument(
        "--rest-offset",
        type=offset_mm,
        default=(0.0, 0.0, 0.0),
        metavar="X,Y,Z",
        help="linear plant: its rest effector this far (mm) from the model's",
    )
    parser.add_argument(
        "--turn",
        type=float,
        default=0.0,
        metavar="DEG",
        help="linear plant: its J turned by DEG about the axis against gravity",
    )
    parser.add_argument(
        "--gain",
        type=positive_float,
        default=1.0,
        metavar="G",
        help="linear plant: its J scaled by G (0.91: about 10%% stiffer than the model)",
    )


def _add_marker_arguments(parser: argparse.ArgumentParser) -> None:
    """The published markers: the tracker's frame, the noise and the occlusions."""
    parser.add_argument(
        "--tracker-offset",
        type=offset_mm,
        default=None,
        metavar="X,Y,Z",
        help="publish the markers in a tracker's frame: the tracker at X,Y,Z (mm, scene "
        "frame; default: the markers in the scene's frame)",
    )
    parser.add_argument(
        "--tracker-turn",
        type=float,
        default=0.0,
        metavar="DEG",
        help="that tracker turned by DEG about the scene's z axis",
    )
    parser.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    parser.add_argument(
        "--loss", default=None, metavar="A:B,...", help="occlude the markers at these steps"
    )


def _add_fault_arguments(parser: argparse.ArgumentParser) -> None:
    """Devices that are missing or fail: servos, the marker publisher, the serial adapter."""
    parser.add_argument(
        "--ids",
        default=None,
        metavar="I,J,...",
        help="servo ids present (default 1..cables; leave one out to emulate a missing servo)",
    )
    parser.add_argument(
        "--fault",
        action="append",
        default=[],
        metavar="ID:KIND:AFTER",
        help="servo ID goes silent or raises an overload after AFTER sync writes "
        "(KIND: silent, overload); repeatable",
    )
    parser.add_argument(
        "--markers-stop-after",
        type=non_negative_int,
        default=None,
        metavar="STEPS",
        help="the marker publisher dies after STEPS control periods (0: it never sends)",
    )
    parser.add_argument(
        "--unplug-after",
        type=positive_int,
        default=None,
        metavar="WRITES",
        help="close the serial device after WRITES sync writes of goal positions (the USB "
        "adapter pulled)",
    )


def _exact_robot(scene: Scene, dt: float) -> tuple[object, str]:
    """The exact robot of a scene (`softservo.emulator.exact`) and which model it runs."""
    from softservo.emulator.exact import ExactRobot
    from softservo.experiments.model_order import choose_model
    from softservo.plant.config_read import read_config

    choice = choose_model(scene, "auto", hardware=True)
    actuator = read_config(scene)[0].actuator
    robot = ExactRobot(scene, choice.build(scene), dt, actuator)
    if choice.warning:
        print(f"softservo emulate: warning: {choice.warning}", file=sys.stderr)
    return robot, f"{choice.order}-order model: {choice.why}"


def parse_ids(text: str) -> list[int]:
    """The ``--ids`` list: distinct servo ids 0..252, at least one (CliError naming a bad one).

    Examples
    --------
    >>> parse_ids("1, 2,4")
    [1, 2, 4]
    """
    parts = [v.strip() for v in text.split(",")]
    try:
        ids = [int(v) for v in parts]
    except ValueError:
        raise CliError(f"--ids must be integers separated by commas, got {text!r}") from None
    if any(not 0 <= i <= MAX_SERVO_ID for i in ids):
        bad = next(i for i in ids if not 0 <= i <= MAX_SERVO_ID)
        raise CliError(f"--ids: servo id {bad} is not in 0..{MAX_SERVO_ID}")
    repeated = sorted({i for i in ids if ids.count(i) > 1})
    if repeated:
        raise CliError(f"--ids: servo id {repeated[0]} is given twice in {text!r}")
    return ids


def main(args: argparse.Namespace) -> int:
    """Run ``softservo emulate``."""
    from softservo import find_scene
    from softservo.emulator.linear_robot import LinearRobot
    from softservo.emulator.robot import EmulatedRobot
    from softservo.emulator.servos import Fault
    from softservo.experiments.spec import parse_loss
    from softservo.plant import make_simulated_robot

    ids = None if args.ids is None else parse_ids(args.ids)
    with from_options():
        faults = [Fault.parse(text) for text in args.fault]
        loss = parse_loss(args.loss) if args.loss else ()
        scene = find_scene(args.scene)
        _refuse_for_cavities(args, scene)
        # absolute: an override's relative mesh is taken from the scene file's folder
        mesh = str(Path(scene.mesh_file).resolve())
        # the fine plant cannot keep up with a real-time loop on a small machine
        overrides = None if args.full_plant else {"plant": {"mesh": mesh}}
        if args.exact:
            robot, which = _exact_robot(scene, 1.0 / args.rate)
            print(f"softservo emulate: the exact robot runs the {which}", file=sys.stderr)
        elif args.plant == "linear":
            rest = [v * 1e-3 for v in args.rest_offset]
            robot = LinearRobot(scene, 1.0 / args.rate, list(loss), rest, args.turn, args.gain)
        else:
            robot = make_simulated_robot(
                scene, args.sensor, 1.0 / args.rate, args.seed, list(loss), overrides
            )
    try:
        if scene.cavities:
            from softservo.emulator.bridge_robot import BridgeRobot

            emulator: EmulatedRobot = BridgeRobot(
                robot, args.publish, serial=args.serial, record=args.record,
                stop_publishing_after=args.markers_stop_after, unplug_after=args.unplug_after,
                tracker=_tracker(args),
            )  # fmt: skip
        else:
            emulator = EmulatedRobot(
                robot, args.publish, serial=args.serial, ids=ids, faults=faults,
                record=args.record, stop_publishing_after=args.markers_stop_after,
                unplug_after=args.unplug_after, tracker=_tracker(args),
            )  # fmt: skip
    except (OSError, ValueError) as exc:
        raise CliError(str(exc)) from None
    done = threading.Event()

    def stop(signum: int, frame: object) -> None:
        done.set()

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    try:
        args.robot_file.write_text(emulator.robot_file(args.rate, emulator.publisher.address))
        emulator.start()
        print(f"serial device: {emulator.link.path}", flush=True)
        print(f"markers: {emulator.publisher.address}", flush=True)
        print(f"robot file: {args.robot_file}", flush=True)
        print(
            f"softservo emulate: {args.scene} at {args.rate:g} Hz, {_devices(emulator)}; "
            "Ctrl-C to stop",
            file=sys.stderr,
            flush=True,
        )
        while not done.wait(0.2):
            pass
    finally:
        emulator.close()
    return 0


def _devices(emulator: Any) -> str:
    """What the emulator serves: its servo ids, or the bridge's cables and pressure channels."""
    settings = getattr(emulator, "settings", None)
    if settings is None:
        return f"servos {sorted(emulator.bus.servos)}"
    names = [c.name for c in settings.cavities]
    return f"serial bridge: {settings.direction.size} cable(s), pressure channels {names}"


def _refuse_for_cavities(args: argparse.Namespace, scene: Scene) -> None:
    """The options a pneumatic scene's emulator (a serial-bridge board) cannot honour."""
    if not scene.cavities:
        return
    for given, flag in (
        (args.ids is not None, "--ids"),
        (bool(args.fault), "--fault"),
        (args.exact, "--exact"),
        (args.plant != "simulated", "--plant linear"),
    ):
        if given:
            raise CliError(
                f"{flag} does not apply to {scene.name}: its pressure cavities are emulated "
                "behind a serial-bridge board (no servo ids, faults or exact/linear robot)"
            )


def _tracker(args: argparse.Namespace) -> tuple[Any, Any] | None:
    """The tracker's pose in the scene (rotation, position in m), or None: the scene's."""
    if args.tracker_offset is None and args.tracker_turn == 0.0:
        return None
    import numpy as np
    from scipy.spatial.transform import Rotation

    rotation = Rotation.from_euler("z", args.tracker_turn, degrees=True).as_matrix()
    offset = args.tracker_offset if args.tracker_offset is not None else (0.0, 0.0, 0.0)
    return rotation, np.asarray(offset, dtype=np.float64) * 1e-3
