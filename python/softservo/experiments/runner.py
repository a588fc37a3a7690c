"""Run one servo experiment, logging every step as it goes.

`run_experiment` runs one `ExperimentSpec` in three phases. Prepare: the robot (the one
given, the hardware of the spec's robot file, or the scene's simulated robot;
`softservo.experiments.robot_side`), the model, the path checked with the run's
allocation, the controller and the loop. Loop: `softservo.control.ServoLoop` for the
spec's steps with a progress bar, every step appended to the run folder's log. Finish
(also after an interruption or a failure): the summary metrics and the figures. A
hardware robot is shut down (cables at zero, torque off) whatever ended the run.
"""

from __future__ import annotations

import datetime as _dt
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    SpinnerColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

import softservo
from softservo.cable_ranges import CableRanges
from softservo.control import ServoLoop, make_controller
from softservo.control.predictor import ModelRobot
from softservo.control.selection import SelectedModel
from softservo.errors import SettingError
from softservo.experiments.allocation_choice import AllocationChoice, PathPlace, choose_allocation
from softservo.experiments.allocators import make_allocator
from softservo.experiments.cable_limits import LimitWatch, run_ranges
from softservo.experiments.circle import CircleChoice
from softservo.experiments.guards import (
    DivergedError,
    DivergenceGuard,
    LimitedRobot,
    divergence_threshold,
)
from softservo.experiments.log import RunLog, StepLog, write_summary
from softservo.experiments.loop_budget import SkippingPacer
from softservo.experiments.metrics import summarise
from softservo.experiments.model_order import ModelChoice, choose_model
from softservo.experiments.realtime import Pacer, short_switch_interval
from softservo.experiments.robot_side import RobotSide, open_side, simulated_side
from softservo.experiments.run_folder import RunFolder
from softservo.experiments.solver_counts import newton_iterations
from softservo.experiments.spec import ExperimentSpec, format_loss
from softservo.experiments.stop_signals import StopSignals
from softservo.interface import DrivenRobot, RobotStop
from softservo.scene import Scene, check_servo_scene
from softservo.toml_check import SceneError
from softservo.view import ViewOptions, open_recorder


class ModelFileError(SceneError):
    """The spec's ``model_file`` cannot be the run's model (the reason in ``reason``)."""

    def __init__(self, reason: str) -> None:
        super().__init__(f"model_file: {reason}")
        self.reason = reason


@dataclass
class ExperimentResult:
    """What a run produced.

    Attributes
    ----------
    folder : Path
        The run folder (``run.json``, ``steps.jsonl``, ``summary.json``, the PNG figures).
    summary : dict
        The metrics (`softservo.experiments.metrics.summarise`) plus the run's settings.
    figures : list of Path
        PNG files written.
    log : RunLog
        The steps, as logged.
    interrupted : bool
        True when the run was stopped (Ctrl-C) before its last step.
    error : str
        Why the run stopped early, if it failed ("" otherwise).
    """

    folder: Path
    summary: dict[str, Any]
    figures: list[Path] = field(default_factory=list)
    log: RunLog | None = None
    interrupted: bool = False
    error: str = ""


def resolve_scene(scene: str | Path | Scene) -> Scene:
    """A scene from a built-in name, a path, or a Scene."""
    return scene if isinstance(scene, Scene) else softservo.find_scene(scene)


@dataclass
class _Show:
    """How a run shows itself: progress bar, figures, console, 3-D recording."""

    progress: bool
    plots: bool
    console: Console
    view: ViewOptions | None


def run_experiment(
    spec: ExperimentSpec,
    scene: str | Path | Scene,
    out: str | Path | None = None,
    *,
    model: ModelRobot | None = None,
    plant: DrivenRobot | None = None,
    trajectory: CircleChoice | None = None,
    progress: bool = True,
    plots: bool = True,
    console: Console | None = None,
    view: ViewOptions | None = None,
) -> ExperimentResult:
    """Run one experiment and write its folder.

    The spec defines the run. ``model``, ``plant`` and ``trajectory`` hand over objects
    already built in Python that no spec can name (a model of a basis built on the fly, a
    stand-in robot or one the caller opened, a path chosen beforehand); ``progress``,
    ``plots``, ``console`` and ``view`` say how the run shows itself.

    Parameters
    ----------
    spec : ExperimentSpec
        The run: controller, gains, steps, loss, sensor, path, model order, robot.
    scene : str, Path or Scene
        The robot (built-in name or scene file); the model is built from it, and the
        simulated robot too unless the spec names a robot file or ``plant`` is given.
    out : str or Path, optional
        Run folder (created); default the spec's ``out``.
    model : ModelRobot, optional
        The controller's model (default: the spec's ``model_file``, else the model its
        ``model_order`` chooses for the scene, `softservo.experiments.model_order`).
    plant : softservo.interface.DrivenRobot, optional
        The robot to control, declaring its capabilities: a `SimulatedPlant` (ground truth)
        or a `SafeRobot` (hardware, shut down at the end of the run). Default: the hardware
        of the spec's ``robot_file``, else the simulated robot of `softservo.plant` with the
        spec's sensor, loss and seed.
    trajectory : CircleChoice, optional
        Default: `default_circle` on the model.
    progress : bool
        Show a progress bar on stderr.
    plots : bool
        Write the figures.
    console : rich.console.Console, optional
        Where the progress bar goes (default: stderr).
    view : softservo.view.ViewOptions, optional
        The 3-D recording (default: ``run.rrd`` in the folder when rerun-sdk is installed)
        and the live view.

    Returns
    -------
    ExperimentResult
        Also when interrupted (``interrupted=True``) or failed (``error``): every step
        done is in the log and the summary covers it.

    Raises
    ------
    ValueError
        Neither ``out`` nor the spec's ``out`` names a folder.
    """
    scene_obj = resolve_scene(scene)
    folder = out if out is not None else spec.out
    if folder is None:
        raise SettingError("out", "is not set: the run needs a folder (an argument or the spec's)")
    show = _Show(progress, plots, console if console is not None else Console(stderr=True), view)
    with StopSignals() as signals:
        # A stop signal while the folder is being claimed is raised only once the claim is
        # whole, inside it, so the claim is released (and a folder it created removed).
        signals.hold()
        with RunFolder(folder) as claim:
            signals.release()
            return _run_in_folder(spec, scene_obj, claim, signals, show, model, plant, trajectory)


def _run_in_folder(
    spec: ExperimentSpec,
    scene: Scene,
    claim: RunFolder,
    signals: StopSignals,
    show: _Show,
    model: ModelRobot | None,
    plant: DrivenRobot | None,
    trajectory: CircleChoice | None,
) -> ExperimentResult:
    """`run_experiment` once the folder is claimed: prepare, loop, finish."""
    check_servo_scene(scene)
    # Preparing can take minutes (a heavy robot's circle choice): say what is going on.
    with _preparation(show.progress, show.console) as say:
        side = open_side(spec, scene, plant)  # None: the simulated robot, once the model is
        try:
            model_choice: ModelChoice | None = None
            if model is None:
                say("building the model")
                hardware = side is not None and side.base.capabilities.hardware_safety
                model, model_choice = _model(spec, scene, hardware)
            if side is None:
                say("building the simulated robot")
                side = simulated_side(spec, scene)
            prepared = _prepare(spec, scene, side, model, model_choice, trajectory, say)
        except BaseException:
            if side is not None:
                side.close("the run could not start")  # a robot opened is left at rest
            raise
    try:
        run = _assemble(prepared, show.console)
        outcome = _loop(run, claim, signals, show)
    finally:
        side.close("the run could not start")  # a no-op once the loop has shut it down
    return _finish(run, outcome, claim, signals, show.plots)


@dataclass
class _Prepared:
    """What the prepare phase found: the model, the ranges, the allocation, the warnings."""

    spec: ExperimentSpec
    scene: Scene
    side: RobotSide
    model_choice: ModelChoice | None
    chosen: AllocationChoice
    model: ModelRobot  # as the controller sees it (on the servoed axes)
    solving_model: ModelRobot  # the model itself, for its solver statistics
    ranges: CableRanges
    warnings: list[str]


def _prepare(
    spec: ExperimentSpec,
    scene: Scene,
    side: RobotSide,
    model: ModelRobot,
    model_choice: ModelChoice | None,
    trajectory: CircleChoice | None,
    say: Callable[[str], None],
) -> _Prepared:
    """The cable ranges, the allocation with its checked path, the loop's model, the warnings."""
    resolved = spec.for_scene(scene)
    ranges = run_ranges(scene, side.base)  # one range per cable, for every part below
    side.check_start(model)  # hardware: refuse a first marker far from the model
    chosen = choose_allocation(
        resolved.allocation or "auto",
        model,
        spec.trajectory,
        tuple(resolved.trajectory.axes or ()),
        trajectory,
        say,
        PathPlace(ranges, side.origin),
    )
    warnings = [model_choice.warning] if model_choice and model_choice.warning else []
    model, more = side.prepare_loop(model, model_choice, say)
    warnings += more
    solving_model = model
    if chosen.trajectory.axes:  # servo only these coordinates (an under-actuated robot)
        model = SelectedModel(model, chosen.trajectory.axes)
        side.select(chosen.trajectory.axes)
    warnings += side.gain_warnings(spec, model, say)
    spec = replace(spec, config=resolved.config)  # the scene's loss mode where none is set
    return _Prepared(
        spec, scene, side, model_choice, chosen, model, solving_model, ranges, warnings
    )


def _model(
    spec: ExperimentSpec, scene: Scene, hardware: bool
) -> tuple[ModelRobot, ModelChoice | None]:
    """The spec's model file, else the model its order chooses (on hardware: a fast one)."""
    if spec.model_file is not None:
        from softservo.experiments.model_file import load_model

        try:
            return load_model(spec.model_file, scene), None
        except (SceneError, FileNotFoundError) as exc:
            raise ModelFileError(str(exc)) from None
    choice = choose_model(scene, spec.model_order, hardware)
    return choice.build(scene), choice


@dataclass
class _Run:
    """A prepared run put together: the controller's loop, its guards, its pacing, its log."""

    prepared: _Prepared
    loop: ServoLoop
    robot: LimitedRobot
    guard: DivergenceGuard
    limit_watch: LimitWatch
    pacer: Pacer | SkippingPacer | None
    metadata: dict[str, Any]

    @property
    def spec(self) -> ExperimentSpec:
        """The run's spec."""
        return self.prepared.spec

    @property
    def side(self) -> RobotSide:
        """The run's robot."""
        return self.prepared.side


def _assemble(p: _Prepared, console: Console) -> _Run:
    """Print the warnings; build the controller, the guarded robot and the loop."""
    for warning in p.warnings:
        console.print(f"[yellow]warning:[/] {warning}", highlight=False, soft_wrap=True)
    spec, chosen, choice = p.spec, p.chosen, p.chosen.trajectory
    # With the QP the model's own increments keep its cables taut too (an over-actuated
    # model under the pseudo-inverse lets antagonists go slack, and its Ĵ assumes them taut).
    qp = chosen.allocation == "qp"
    model_allocator = make_allocator("qp-model", p.model, chosen.min_tension) if qp else None
    controller = make_controller(
        spec.controller, p.model, spec.config, chosen.allocator, model_allocator=model_allocator
    )
    if chosen.initial is not None:
        controller.reset(chosen.initial)  # robot and model inputs start with the slack taken up
    ranges = p.ranges
    robot = LimitedRobot(
        p.side.robot, ranges.lower, ranges.upper, ranges.names, p.side.command_sent
    )
    size = choice.size if np.isfinite(choice.size) else spec.trajectory.size
    guard = DivergenceGuard(divergence_threshold(size), ranges.upper, robot.names)
    loop = ServoLoop(robot, controller, choice.trajectory)
    return _Run(p, loop, robot, guard, LimitWatch(ranges), p.side.pacer(spec), _metadata(p))


def _metadata(p: _Prepared) -> dict[str, Any]:
    """The run's ``run.json``: what ran, on what, with which settings."""
    scene, spec = p.scene, p.spec
    metadata = {
        "softservo_run": 1,
        "started": _dt.datetime.now().isoformat(timespec="seconds"),
        "scene": scene.name,
        "scene_file": str(scene.path) if scene.path else None,
        "controller": spec.controller,
        "loss": format_loss(spec.loss),
        "spec": spec.to_dict(),
        "trajectory": p.chosen.trajectory.to_dict(),
        "plant": type(p.side.robot).__name__,
        "dt": float(p.side.robot.dt),
        "cable_names": [c.name for c in scene.cables] + [c.name for c in scene.cavities],
        "n_cavities": len(scene.cavities),
        "units": "m, N, s (cavities: Pa, m^3)",
    }
    if p.model_choice is not None:
        metadata["model"] = p.model_choice.to_dict()
    metadata.update(p.side.metadata())
    return metadata


@dataclass
class _Outcome:
    """How the loop ended."""

    started: float
    recording: dict[str, Any]
    n_done: int = 0
    interrupted: bool = False
    error: str = ""
    diverged: bool = False
    clamped_steps: int = 0
    ended: str = "completed"


def _loop(run: _Run, claim: RunFolder, signals: StopSignals, show: _Show) -> _Outcome:
    """Run the steps, each logged as it ends; whatever ends the loop, the robot is at rest."""
    spec, side, folder = run.spec, run.side, claim.path
    p = run.prepared
    claim.keep_earlier_run()
    recorder = open_recorder(
        show.view, folder, p.scene, p.solving_model, side.base, p.chosen.trajectory.trajectory,
        spec.steps, None if run.pacer is None else run.pacer.hz,
    )  # fmt: skip
    recorder.on_start()
    outcome = _Outcome(time.perf_counter(), {})
    paced = short_switch_interval() if run.pacer is not None else nullcontext()
    with (
        StepLog(folder, run.metadata) as log,
        _progress(show.progress, show.console) as bar,
        paced,
    ):
        task = bar.add_task(f"{spec.controller} on {p.scene.name}", total=spec.steps)
        try:
            side.start(folder, p.chosen.initial)  # hardware: to the initial command first
            for _ in range(spec.steps):
                _step(run, log, recorder, signals, outcome, show.console)
                bar.advance(task)
        except KeyboardInterrupt:
            outcome.interrupted = True
            outcome.ended = f"interrupted ({signals.received or 'SIGINT'})"
        except DivergedError as exc:
            outcome.diverged, outcome.error = True, f"step {run.loop.k - 1}: {exc}"
        except (softservo.FemError, ValueError, ArithmeticError, RobotStop) as exc:
            outcome.error = f"step {run.loop.k}: {exc}"
        except OSError as exc:  # the log cannot be written (disk full, size limit): the
            outcome.error = f"step {run.loop.k}: cannot write the step log: {exc}"  # summary is
        finally:
            signals.hold()  # until the summary is on disk a signal is only noted
            if outcome.error:
                outcome.ended = f"error: {outcome.error}"
            side.finish(outcome.ended)  # hardware: cables back to zero, torque off
            recorder.on_end(outcome.ended)
        outcome.n_done = log.n_written
    outcome.recording = recorder.summary()
    return outcome


def _step(
    run: _Run,
    log: StepLog,
    recorder: Any,
    signals: StopSignals,
    outcome: _Outcome,
    console: Console,
) -> None:
    """One period: pace, step the loop, log it, check the guards."""
    side, robot, pacer = run.side, run.robot, run.pacer
    extra: dict[str, Any] = {}
    if pacer is not None:
        waited = pacer.wait()
        recorder.pause()  # the recording waits for this period's idle time
    side.before_step()
    cpu0 = time.process_time()
    record = run.loop.step()
    extra["cpu"] = {"step": time.process_time() - cpu0, "send": robot.send_cpu}
    extra["newton"] = {
        # no model solve this step (held): no iterations
        "model": newton_iterations(run.prepared.solving_model)
        if record.times["model_solve"]
        else 0,
        "plant": newton_iterations(side.base),
    }
    (truth, tension), compute = side.after_step(record, extra)
    if pacer is not None:
        extra["deadline_miss"] = pacer.finish(compute, record.times["loop"])
        record = record.with_times(wait=waited)
    extra["wall_time"] = time.perf_counter() - outcome.started
    extra["clamped"] = robot.clamped  # by range or speed: what was sent differs
    if robot.clamped:
        outcome.clamped_steps += 1
        asked = record.delta_a_asked
        assert asked is not None  # a clamped step keeps what was asked
        for warning in run.limit_watch.check(record.step, asked, record.delta_a):
            console.print(f"[yellow]warning:[/] {warning}", highlight=False)
    with signals.deferred():  # a step's line is written whole
        log.write(record, truth, tension, extra)
    recorder.on_step(record, None if side.measured else truth, tension, extra)
    if not side.measured or np.isfinite(truth).all():  # measured: lost = no measurement
        run.guard.check(truth, record.desired, record.delta_a)


def _finish(
    run: _Run, outcome: _Outcome, claim: RunFolder, signals: StopSignals, plots: bool
) -> ExperimentResult:
    """The summary on disk, then the figures; a stop signal meanwhile is booked, not lost."""
    folder = claim.path
    summary, run_log = _summary(folder, run.spec, outcome.n_done)
    summary.update(_settings(run, outcome, claim, signals))
    if run.prepared.model_choice is not None:
        summary["model"] = run.prepared.model_choice.to_dict()
    if run.spec.model_file is not None:  # which model the controllers ran
        summary["model_file"] = str(run.spec.model_file)
    if run.pacer is not None:
        summary["realtime"] = run.pacer.summary()
    run.side.summary(summary, folder, run_log)
    write_summary(folder, summary)
    interrupted = outcome.interrupted
    figures: list[Path] = []
    if plots and run_log is not None:
        try:
            signals.release()  # a Ctrl-C that came meanwhile skips the figures
            from softservo.plots import write_run_figures

            figures = write_run_figures(run_log, folder, summary)
        except KeyboardInterrupt:
            interrupted = summary["interrupted"] = True
            summary["stopped_by"] = signals.received
            summary["figures_note"] = "interrupted while drawing the figures"
        signals.hold()
        summary["figures"] = [str(p) for p in figures]
        write_summary(folder, summary)
    if signals.release(raise_pending=False) and not interrupted:
        interrupted = summary["interrupted"] = True  # came after the last step: all is kept
        summary["stopped_by"] = signals.received
        write_summary(folder, summary)
    return ExperimentResult(folder, summary, figures, run_log, interrupted, summary["error"] or "")


def _settings(
    run: _Run, outcome: _Outcome, claim: RunFolder, signals: StopSignals
) -> dict[str, Any]:
    """The run's settings and how it went, for the summary."""
    spec, p = run.spec, run.prepared
    config, chosen, initial = spec.config, p.chosen, p.chosen.initial
    return {
        "scene": p.scene.name,
        "n_cavities": len(p.scene.cavities),
        "controller": spec.controller,
        "sensor": p.side.sensor(spec),
        "loss": format_loss(spec.loss),
        "kp": config.kp,
        "kps": config.kps,
        "kpo": config.kpo,
        "p": config.p,
        "loss_mode": config.mode_while_lost,
        "switch_blend": config.switch_blend,
        "model_feedforward": config.model_feedforward,
        "allocation": chosen.allocation,
        "allocation_choice": chosen.reason,
        "circle": chosen.trajectory.to_dict(),
        "initial_command_mm": None if initial is None else (initial * 1e3).tolist(),
        "qp_min_tension_n": chosen.min_tension if chosen.allocation == "qp" else None,
        "wall_time_s": time.perf_counter() - outcome.started,
        "interrupted": outcome.interrupted,
        "stopped_by": signals.received,
        "error": outcome.error
        or (None if outcome.n_done else "the run stopped before its first step"),
        "out": str(claim.path),
        "earlier_run_moved_to": str(claim.archived) if claim.archived else None,
        "warnings": p.warnings,
        "diverged": outcome.diverged,
        "divergence_threshold_mm": run.guard.threshold * 1e3,
        "clamped_steps": outcome.clamped_steps,
        "cable_ranges_mm": p.ranges.to_dict(),
        "steps_at_cable_limit": run.limit_watch.steps_at_limit,
        "recording": outcome.recording,
        "figures": [],
    }


def _summary(
    folder: Path, spec: ExperimentSpec, n_done: int
) -> tuple[dict[str, Any], RunLog | None]:
    """The metrics of the steps logged (just ``steps: 0`` when there are none)."""
    if n_done == 0:
        return {"steps": 0}, None
    run_log = RunLog.read(folder)
    start = spec.metric_start
    note = None
    if n_done <= start:
        note = f"only {n_done} steps: the metrics cover all of them, start-up included"
        start = 0
    summary = summarise(run_log, start, spec.controller == "switched")
    if note:
        summary["metric_note"] = note
    return summary, run_log


@contextmanager
def _preparation(enabled: bool, console: Console | None) -> Iterator[Callable[[str], None]]:
    """A spinner with the time spent and a line saying what is being prepared.

    Where the console is no terminal (a log file) each phase is one plain line instead.
    """
    console = console if console is not None else Console(stderr=True)
    if enabled and not console.is_terminal:
        phases: list[str] = []
        started = time.perf_counter()

        def say(text: str) -> None:
            phase = text.split(":", 1)[0]
            if phase not in phases:
                phases.append(phase)
                elapsed = time.perf_counter() - started
                console.print(f"preparing: {phase} ({elapsed:.0f} s)", highlight=False)

        yield say
        return
    with Progress(
        SpinnerColumn(),
        TextColumn("preparing: {task.description}"),
        TimeElapsedColumn(),
        console=console,
        disable=not enabled,
        transient=True,
    ) as bar:
        task = bar.add_task("", total=None)
        yield lambda text: bar.update(task, description=text)


def _progress(enabled: bool, console: Console | None) -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console if console is not None else Console(stderr=True),
        disable=not enabled,
    )
