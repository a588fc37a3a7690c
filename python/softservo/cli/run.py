"""``softservo run``: servo the simulated robot along a path (the paper's circle), log and plot.

Builds the model robot of SCENE and its simulated robot, runs the chosen controller for N
steps with a progress bar, writes every step to ``--out DIR/steps.jsonl`` as it goes, then
the summary (``summary.json``, a table, or ``--json``) and the figures (PNG) in DIR.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

import softservo
from softservo.cli.common import (
    CliError,
    from_options,
    latency_steps,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    print_json,
)
from softservo.cli.path_options import add_path_arguments, path_spec
from softservo.cli.run_names import default_run_folder
from softservo.cli.view_options import add_view_arguments, view_options
from softservo.control import CONTROLLERS, ControllerConfig
from softservo.control.config import LOSS_MODES, MODEL_FEEDFORWARDS, SWITCH_BLENDS
from softservo.experiments import (
    PAPER_LOSS,
    ExperimentSpec,
    parse_loss,
    run_experiment,
)
from softservo.experiments.circle import UnreachableCircleError, default_plane, up_direction
from softservo.experiments.model_order import MODEL_ORDERS
from softservo.experiments.plant_factory import PlantUnavailableError, plant_overrides
from softservo.experiments.robot_side import RobotSetupError
from softservo.experiments.run_folder import RunFolderError
from softservo.experiments.runner import ExperimentResult, ModelFileError
from softservo.experiments.scene_defaults import passing_options
from softservo.experiments.spec import ALLOCATIONS, MIN_REALTIME_HZ, SENSORS, format_loss
from softservo.experiments.stop_signals import StopSignals
from softservo.interface import RobotStop

#: Longest run accepted (about 5.5 h at the Diamond's 50 Hz, a log of about 1.5 GB).
MAX_STEPS = 1_000_000
#: The gain options, and the controllers that use each one.
GAIN_OPTIONS = {
    "kp": ("closed-loop", "switched"),
    "kps": ("closed-loop", "switched"),
    "kpo": ("open-loop", "switched"),
    "p": ("switched",),
}


def ignored_gains(args: argparse.Namespace) -> list[str]:
    """Warnings for gain options given to a controller that does not use them."""
    return [
        f"--{name} has no effect on the {args.controller} controller (used by "
        f"{' and '.join(users)})"
        for name, users in GAIN_OPTIONS.items()
        if getattr(args, name) is not None and args.controller not in users
    ]


def realtime_rate(text: str) -> float:
    """Parse a paced rate in Hz, at least `MIN_REALTIME_HZ` (an argparse type)."""
    value = positive_float(text)
    if value < MIN_REALTIME_HZ:
        raise argparse.ArgumentTypeError(
            f"must be at least {MIN_REALTIME_HZ:g} Hz (a step every {1 / MIN_REALTIME_HZ:g} s), "
            f"got {text}"
        )
    return value


def offset_mm(text: str) -> tuple[float, float, float]:
    """Parse ``X,Y,Z`` (three finite numbers, mm; an argparse type)."""
    parts = text.split(",")
    try:
        values = tuple(float(v) for v in parts)
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected X,Y,Z in mm (e.g. 1,0,0), got {text!r}")
    return values


def switch_step(text: str) -> str | float:
    """Parse ``--switch-step``: "path", "off" or a limit in mm > 0 (an argparse type)."""
    if text in ("path", "off"):
        return text
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(
            f"expected path, off or a limit in mm > 0 (e.g. 0.2), got {text!r}"
        )
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the options of ``softservo run``."""
    parser.add_argument("scene", help="built-in name (diamond) or a .toml scene file")
    _add_controller_arguments(parser)
    _add_simulated_robot_arguments(parser)
    add_path_arguments(parser)
    _add_run_arguments(parser)
    add_view_arguments(parser)
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--json", action="store_true", help="print one JSON summary on stdout")


def _add_controller_arguments(parser: argparse.ArgumentParser) -> None:
    """The controller, its steps, gains, loss schedule, options and allocation."""
    parser.add_argument(
        "--controller",
        choices=sorted(CONTROLLERS),
        default="closed-loop",
        help="control scheme (default closed-loop)",
    )
    parser.add_argument(
        "--steps",
        type=positive_int,
        default=700,
        help=f"control periods (700, at most {MAX_STEPS})",
    )
    # Gains default to None so that one given to a controller that ignores it is reported.
    parser.add_argument("--kp", type=positive_float, default=None, help="controller 1 gain (0.5)")
    parser.add_argument("--kps", type=positive_float, default=None, help="controller 2 gain (0.5)")
    parser.add_argument("--kpo", type=positive_float, default=None, help="open-loop gain (0.5)")
    parser.add_argument("--p", type=positive_float, default=None, help="switch blend in (0, 1)")
    parser.add_argument(
        "--loss",
        default=None,
        metavar="A:B,...",
        help="read steps without markers, half-open ranges (default for switched: "
        f"{format_loss(PAPER_LOSS)}; otherwise none)",
    )
    parser.add_argument(
        "--loss-mode",
        choices=LOSS_MODES,
        default=None,
        help="while lost: converge to the model's input (paper) or carry the "
        "closed-loop correction (default: the scene's [control] loss_mode, else converge)",
    )
    parser.add_argument(
        "--switch-blend",
        choices=SWITCH_BLENDS,
        default="paper",
        help="converge blend at the switch to open loop: paper (eq. (25) as printed) or "
        "feedforward (the model's increment passed on whole)",
    )
    parser.add_argument(
        "--switch-step",
        type=switch_step,
        default="path",
        metavar="path|MM|off",
        help="largest motion a switch's transition adds in a period: path (default: the "
        "path's own step), a limit in mm, or off (eq. (25) and the fade-in unbounded)",
    )
    parser.add_argument(
        "--model-feedforward",
        choices=MODEL_FEEDFORWARDS,
        default="robot-increment",
        help="controller 2's feed-forward: robot-increment (default: the model does not lag "
        "the robot) or none (the paper's law)",
    )
    parser.add_argument(
        "--allocation",
        choices=ALLOCATIONS,
        default=None,
        help="pseudo-inverse (paper), the cables-stay-taut QP, or auto: pinv where its path "
        "check passes, else qp (default: the scene's, else auto)",
    )


def _add_simulated_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """The simulated robot's sensor, latency, noise, mismatch and seed."""
    parser.add_argument(
        "--sensor",
        choices=SENSORS,
        default="ideal",
        help="simulated robot's sensor (default ideal: markers + noise)",
    )
    parser.add_argument(
        "--latency",
        type=latency_steps,
        default=None,
        help="measurement latency in steps (default: the scene's)",
    )
    parser.add_argument(
        "--noise",
        type=non_negative_float,
        default=None,
        metavar="MM",
        help="sensor noise σ per axis, mm (default: the scene's)",
    )
    parser.add_argument(
        "--modulus-scale",
        type=positive_float,
        default=None,
        metavar="S",
        help="simulated robot's Young's modulus = S × the model's (default: the scene's)",
    )
    parser.add_argument(
        "--attach-offset",
        type=offset_mm,
        default=None,
        metavar="X,Y,Z",
        help="move every cable attachment of the simulated robot, mm (default: the scene's)",
    )
    parser.add_argument("--seed", type=non_negative_int, default=0, help="noise seed (0)")


def _add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The path's lift, the metrics' start, the folder, the pace, the robot and the model."""
    parser.add_argument(
        "--lift",
        type=non_negative_float,
        default=None,
        help="path centre from the settled effector against gravity, mm; negative: with "
        "gravity (default: the scene's [control] lift, else the lowest of 0, 5, 10... that "
        "passes the path check)",
    )
    parser.add_argument(
        "--settle",
        type=non_negative_int,
        default=None,
        help="metrics skip steps k < SETTLE (default: approach + 20 = 40)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="run folder (default runs/SCENE-CONTROLLER)"
    )
    parser.add_argument(
        "--realtime",
        type=realtime_rate,
        default=None,
        metavar="HZ",
        help="pace the loop at HZ and report deadline misses",
    )
    parser.add_argument(
        "--robot",
        type=Path,
        default=None,
        metavar="ROBOT.toml",
        help="drive the hardware this robot file describes instead of the simulated robot "
        "(docs/hardware.md)",
    )
    parser.add_argument(
        "--rate",
        type=positive_float,
        default=None,
        metavar="HZ",
        help="with --robot: the control rate, in place of the robot file's [loop] rate_hz",
    )
    parser.add_argument(
        "--model-order",
        choices=MODEL_ORDERS,
        default="auto",
        help="the controller's model: reduced, full, or auto (default: on hardware the "
        "reduced model when a basis matching the scene exists, the shipped one for a built-in "
        "robot; on the simulated robot the scene's [reduction] table decides)",
    )
    parser.add_argument(
        "--model",
        type=Path,
        default=None,
        metavar="CAL.toml",
        help="the controllers' model from this scene file (e.g. softservo identify's); the "
        "simulated robot stays SCENE's",
    )


def loss_warnings(args: argparse.Namespace) -> list[str]:
    """Warnings for ``--loss`` intervals that start after the run's last step (lose nothing)."""
    if args.loss is None or getattr(args, "robot", None) is not None:
        return []
    try:
        late = [(a, b) for a, b in parse_loss(args.loss) if a >= args.steps]
    except ValueError:
        return []  # a malformed --loss is refused with the other options

    return [
        f"--loss {format_loss(tuple(late))}: starts after the run's {args.steps} steps, so "
        "no marker is lost there"
    ] if late else []  # fmt: skip


def spec_from_args(args: argparse.Namespace, scene: softservo.Scene) -> ExperimentSpec:
    """The experiment the options describe (raises ValueError naming a bad option)."""
    hardware = getattr(args, "robot", None) is not None
    if args.loss is not None and hardware:
        raise ValueError(
            "--loss schedules the simulated robot's marker loss; with --robot the markers are "
            "the tracker's (leave --loss out)"
        )
    if args.loss is None:
        # on hardware no loss is scheduled: the markers are lost when the tracker loses them
        loss = PAPER_LOSS if args.controller == "switched" and not hardware else ()
    else:
        loss = parse_loss(args.loss)
    if args.steps > MAX_STEPS:
        raise ValueError(
            f"--steps {args.steps} is more than {MAX_STEPS} (hours of robot time and a log of "
            "gigabytes); split it into shorter runs"
        )
    gains = {name: getattr(args, name) for name in GAIN_OPTIONS if getattr(args, name) is not None}
    if "p" in gains and not 0.0 < gains["p"] < 1.0:
        raise ValueError(f"--p must lie in the open interval (0, 1), got {gains['p']:g}")
    config = ControllerConfig(
        **gains,
        loss_mode=args.loss_mode,
        switch_blend=args.switch_blend,
        switch_bound=args.switch_step != "off",
        switch_step_limit=args.switch_step * 1e-3 if isinstance(args.switch_step, float) else None,
        model_feedforward=args.model_feedforward,
    )
    if args.lift is not None and not math.isfinite(args.lift):
        raise ValueError(f"--lift must be a finite number of mm, got {args.lift:g}")
    _check_robot_options(args)
    trajectory = path_spec(args, 3 * len(scene.effectors))
    return ExperimentSpec(
        controller=args.controller,
        steps=args.steps,
        config=config,
        loss=loss,
        sensor=args.sensor,
        seed=args.seed,
        allocation=args.allocation,
        trajectory=trajectory,
        realtime_hz=args.realtime,
        settle_steps=args.settle,
        plant_overrides=plant_overrides(
            scene,
            latency=args.latency,
            noise_mm=args.noise,
            modulus_scale=args.modulus_scale,
            attach_offset_mm=args.attach_offset,
        ),
        model_order=getattr(args, "model_order", "auto"),
        model_file=getattr(args, "model", None),
        robot_file=getattr(args, "robot", None),
        rate_hz=getattr(args, "rate", None),
        out=args.out,
    )


def _check_robot_options(args: argparse.Namespace) -> None:
    """The robot and model options that exclude each other, named as options."""
    if getattr(args, "model", None) is not None and getattr(args, "model_order", "auto") != "auto":
        raise ValueError(
            f"--model-order {args.model_order} chooses among SCENE's models; with --model "
            "the controllers run CAL.toml's (its own [reduction] table decides)"
        )
    if getattr(args, "rate", None) is not None and getattr(args, "robot", None) is None:
        raise ValueError("--rate sets the control rate of a --robot run (use --realtime HZ to "
                         "pace the simulated robot)")  # fmt: skip


def _fmt(value: object, unit: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        return f"{value:.3f}{unit}" if abs(value) < 1e4 else f"{value:.4g}{unit}"
    return f"{value}{unit}"


def summary_table(summary: dict) -> Table:
    """The summary as a terminal table."""
    table = Table(title=f"{summary['controller']} on {summary['scene']}")
    table.add_column("metric")
    table.add_column("value", justify="right")
    rows = [
        ("steps", "steps", ""),
        ("mean error robot − desired", "mean_error_mm", " mm"),
        ("max error robot − desired", "max_error_mm", " mm"),
        ("mean error model − robot", "model_mean_error_mm", " mm"),
        ("mean error while tracked", "mean_error_mm_tracked", " mm"),
        ("mean error while lost", "mean_error_mm_lost", " mm"),
        ("max error while lost", "max_error_mm_lost", " mm"),
        ("largest jump at a switch", "max_switch_jump_mm", " mm"),
        ("model step rate", "model_step_hz", " Hz"),
        ("controller step rate", "control_step_hz", " Hz"),
        ("smallest model cable tension", "model_min_tension_n", " N"),
        ("smallest robot cable tension", "robot_min_tension_n", " N"),
    ]
    if summary.get("n_cavities"):  # the multipliers are cavity pressures (Pa) too
        rows = [
            (lbl, key, unit)
            if not key.endswith("tension_n")
            else (lbl.replace("cable tension", "cable tension or pressure"), key, " (N or Pa)")
            for lbl, key, unit in rows
        ]
    for label, key, unit in rows:
        if key in summary:
            table.add_row(label, _fmt(summary[key], unit))
    if summary.get("allocation"):
        why = summary.get("allocation_choice")
        table.add_row(
            "allocation", f"{summary['allocation']} ({why})" if why else summary["allocation"]
        )
    rt = summary.get("realtime")
    if rt and rt.get("compute_ms"):
        table.add_row("real time: rate asked", _fmt(rt["realtime_hz"], " Hz"))
        table.add_row("deadline misses", f"{rt['deadline_misses']} of {summary['steps']}")
        c = rt["compute_ms"]
        table.add_row(
            "compute p50 / p90 / p99 / max",
            f"{c['p50']:.1f} / {c['p90']:.1f} / {c['p99']:.1f} / {c['max']:.1f} ms",
        )
        table.add_row("loop overruns (with the simulated robot)", str(rt["loop_overruns"]))
    model = summary.get("model")
    if model:
        table.add_row("model", f"{model['order']} order: {model['why']}")
    budget = (rt or {}).get("budget")
    if budget:
        budget_rows(table, budget)
    hw = summary.get("hardware")
    if hw:  # softservo run --robot: the bus, the markers and how the run ended
        for label, key in (
            ("bus round trip p50 / p99", "bus_ms"),
            ("marker age p50 / p99", "marker_age_ms"),
        ):
            if hw.get(key):
                table.add_row(label, f"{hw[key]['p50']:.1f} / {hw[key]['p99']:.1f} ms")
        down = hw["shutdown"]
        table.add_row("ended", str(summary.get("ended")))
        table.add_row(
            "cables back at zero, torque off", f"{down['settled_at_zero']}, {down['torque_off']}"
        )
    return table


def budget_rows(table: Table, budget: dict) -> None:
    """The hardware period's budget: p50 / p99 / max of each part, the slack, the misses."""
    table.add_row("period", f"{budget['period_ms']:.2f} ms")
    for key, label in (
        ("marker_read_ms", "marker read"),
        ("model_ms", "model"),
        ("control_ms", "control"),
        ("bus_write_ms", "bus write"),
        ("bus_read_ms", "bus read"),
        ("other_ms", "rest of the send"),
        ("slack_ms", "slack"),
    ):
        if budget.get(key):
            part = budget[key]
            text = f"{part['p50']:.2f} / {part['p99']:.2f} / {part['max']:.2f} ms"
            table.add_row(f"{label} p50 / p99 / max", text)
    table.add_row(
        "deadline misses, periods skipped",
        f"{budget['deadline_misses']} of {budget['steps']}, {budget['periods_skipped']}",
    )


def main(args: argparse.Namespace) -> int:
    """Run ``softservo run``."""
    try:
        with StopSignals():  # SIGTERM while preparing stops like Ctrl-C too
            return _main(args)
    except (Exception, KeyboardInterrupt) as exc:
        if args.json:  # the JSON reader gets the error too, not just stderr
            failure = {"scene": args.scene, "controller": args.controller, "steps": 0}
            print_json({**failure, "error": str(exc) or "interrupted before the first step"})
        raise


def execute(
    args: argparse.Namespace, *, progress: bool | None = None, console: Console | None = None
) -> ExperimentResult:
    """Run the experiment ``softservo run`` options describe (the CLI and `softservo sweep`).

    Parameters
    ----------
    args : argparse.Namespace
        The options of ``softservo run`` (`add_arguments`).
    progress : bool, optional
        Show the step progress bar (default: unless ``--quiet``).
    console : rich.console.Console, optional
        Where the progress bar goes (default stderr).

    Raises
    ------
    CliError
        A bad option (named), an unusable run folder, no simulated robot, or a hardware
        robot that cannot start.
    """
    scene = softservo.find_scene(args.scene)
    with from_options():
        spec = spec_from_args(args, scene)
    if spec.out is None:  # named for the options that differ from the defaults
        options = argparse.ArgumentParser(add_help=False, allow_abbrev=False)
        add_arguments(options)
        out = default_run_folder(args, options, scene.name, spec.controller)
        spec = dataclasses.replace(spec, out=Path(out))
    try:
        return run_experiment(
            spec,
            scene,
            progress=not args.quiet if progress is None else progress,
            plots=not args.no_plots,
            console=console,
            view=view_options(args),
        )
    except (PlantUnavailableError, RunFolderError, RobotSetupError) as exc:
        raise CliError(str(exc)) from None
    except ModelFileError as exc:
        raise CliError(f"--model: {exc.reason}") from None
    except UnreachableCircleError as exc:  # the path check's hint, in this command's options
        message = path_hint_options(str(exc))
        if spec.on_hardware or not _default_circle(spec):
            raise UnreachableCircleError(message) from None
        raise UnreachableCircleError(f"{message}{_passing_hint(scene, spec)}") from None
    except RobotStop as exc:  # refused before the first step (the robot is at rest)
        raise CliError(f"{exc} (nothing moved; torque is off)") from None


def _default_circle(spec: ExperimentSpec) -> bool:
    """A circle around the settled effector, in a coordinate plane: alternatives can be tried."""
    path = spec.trajectory
    return path.kind == "circle" and path.centre is None and path.normal is None


def _passing_hint(scene: softservo.Scene, spec: ExperimentSpec) -> str:
    """``; passes: --radius 10, --allocation qp`` for the nearby paths the model passes."""
    resolved = spec.for_scene(scene)  # the scene's [control] defaults where the spec has none
    path = resolved.trajectory
    robot = softservo.Robot(scene)
    axes = tuple(path.axes or ())
    requested = resolved.allocation or "auto"
    allocation = "pinv" if requested == "auto" else requested  # auto tried both already
    plane = path.plane or default_plane(up_direction(robot), axes)
    print("softservo run: trying nearby paths on the model...", file=sys.stderr)
    assert path.radius is not None  # for_scene fills it
    found = passing_options(robot, allocation, plane, float(path.radius), axes)
    if not found:
        return "; no smaller circle, other allocation or plane tried passes either"
    flags = []
    for option in found:
        parts = [f"--radius {option.radius * 1e3:g}"] if option.radius != path.radius else []
        parts += [f"--allocation {option.allocation}"] if option.allocation != allocation else []
        parts += [f"--plane {option.plane}"] if option.plane != plane else []
        flags.append(" ".join(parts))
    return "; tried on the model, these pass: " + "; ".join(flags)


#: The path check's hints (`softservo.experiments.circle`) and the options that act on them.
PATH_HINT_OPTIONS = {
    "try a smaller radius, another plane or centre": "try a smaller --radius, another --plane or "
    "--centre",
    "try the taut-cable allocation (qp)": "try --allocation qp",
}


def path_hint_options(message: str) -> str:
    """The path check's message with its hints as ``softservo run`` options."""
    for words, options in PATH_HINT_OPTIONS.items():
        message = message.replace(words, options)
    return message


def _main(args: argparse.Namespace) -> int:
    for warning in ignored_gains(args) + loss_warnings(args):
        print(f"softservo run: warning: {warning}", file=sys.stderr)
    result = execute(args)
    console = Console(quiet=args.json, width=None if sys.stdout.isatty() else 120)
    summary = result.summary
    if summary.get("earlier_run_moved_to"):
        print(
            f"softservo run: {result.folder} held an earlier run: it is kept in "
            f"{summary['earlier_run_moved_to']}",
            file=sys.stderr,
        )
    if args.json:
        print_json(summary)
    else:
        console.print(summary_table(summary))
        console.print(f"log, summary and figures in [bold]{result.folder}[/]")
        for path in result.figures:
            console.print(f"  {path}")
    if result.interrupted:
        by = summary.get("stopped_by") or "interrupt"
        print(
            f"softservo run: stopped by {by} after {summary['steps']} steps; "
            f"log and summary kept in {result.folder}",
            file=sys.stderr,
        )
        return 130
    if result.error:
        print(f"softservo run: failed: {result.error}", file=sys.stderr)
        return 1
    return 0
