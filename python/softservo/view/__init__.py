"""3-D recordings of runs with Rerun: ``RUN_DIR/run.rrd``, a live view, replays side by side.

`open_recorder` gives the runner its recorder: a `RunRecorder` writing ``run.rrd`` (and
streaming to a viewer when asked), or a `NullRecorder` when rerun-sdk (the ``view`` extra)
is not installed. Entity paths: `softservo.view.paths` (docs/view.md).
"""

from __future__ import annotations

import uuid
from pathlib import Path
from typing import Any

import numpy as np

from softservo.scene import Scene
from softservo.view.geometry import Body, plant_body, robot_body
from softservo.view.options import (
    RRD_FILE,
    SPAWN,
    ViewError,
    ViewOptions,
    find_viewer,
    missing_view,
    paced_mesh_interval,
    rerun_available,
    viewer_url,
)
from softservo.view.recorder import NullRecorder, RunRecorder
from softservo.view.threads import idle_priority_refused, started_at_idle

#: Most points of the desired path drawn (a longer path is sampled evenly).
MAX_PATH_POINTS = 20_000
#: The recordings' application id (the viewer groups recordings by it).
APPLICATION_ID = "softservo"


def open_recorder(
    options: ViewOptions | None,
    folder: Path,
    scene: Scene,
    model: object,
    plant: object,
    trajectory: Any,
    steps: int,
    rate_hz: float | None = None,
) -> RunRecorder | NullRecorder:
    """The recorder of one run.

    Parameters
    ----------
    options : ViewOptions or None
        What to record and show (default: ``run.rrd`` only).
    folder : Path
        The run folder (``run.rrd`` goes there).
    scene : Scene
        The model's scene (its mesh and cables).
    model : object
        The controller's model robot (`softservo.Robot` or a reduced robot).
    plant : object
        The robot driven: its own mesh is drawn when it is the simulated robot.
    trajectory : softservo.control.Trajectory
        The desired path.
    steps : int
        The run's steps (the path is drawn over them).
    rate_hz : float, optional
        A paced run's rate: without ``options.every``, meshes at most
        `PACED_MESH_FRAMES_HZ` times a second (`paced_mesh_interval`), and the recording's
        threads at idle priority (`softservo.view.threads`).
    """
    options = options or ViewOptions()
    if not options.record and options.live is None:
        return NullRecorder("recording off")
    if not rerun_available():
        return NullRecorder(f"no recording: {missing_view('the 3-D recording')}")
    try:
        n = min(int(steps) + 1, MAX_PATH_POINTS)
        ks = np.unique(np.linspace(0, int(steps), n).round().astype(int))
        path = np.array([trajectory.position(int(k)) for k in ks])
        names = list(getattr(model, "cable_names", []))
        model_body: Body | None = robot_body(scene, model)
        every = options.every if options.every is not None else paced_mesh_interval(rate_hz)

        def start() -> RunRecorder:
            stream, description = _open_stream(options, Path(folder), scene)
            bodies = (model_body, plant_body(plant))
            return RunRecorder(stream, *bodies, path, names, every, description)

        if rate_hz is None:
            return start()
        # a paced run: the recording's threads run on the time the loop leaves
        recorder, lowered = started_at_idle(start)
        recorder.idle_threads = lowered
        recorder.description["threads_at_idle_priority"] = len(lowered)
        if refused := idle_priority_refused():
            recorder.description["idle_priority_note"] = refused
        return recorder
    except Exception as exc:  # the recording is an aid: without it the run still goes
        return NullRecorder(f"no recording: {type(exc).__name__}: {exc}")


def _open_stream(options: ViewOptions, folder: Path, scene: Scene) -> tuple[Any, dict[str, Any]]:
    """A recording stream with its sinks: ``run.rrd``, and the live viewer if asked."""
    import rerun as rr

    from softservo.view.blueprint import run_blueprint

    stream = rr.RecordingStream(APPLICATION_ID, recording_id=uuid.uuid4())
    sinks: list[Any] = []
    description: dict[str, Any] = {"file": None, "live": options.live}
    if options.record:
        path = folder / RRD_FILE
        sinks.append(rr.FileSink(str(path)))
        description["file"] = str(path)
    try:  # a viewer that cannot be spawned or reached costs the live view, not the file
        if options.live == SPAWN:
            find_viewer()
            stream.spawn(port=options.port, connect=False)
            sinks.append(rr.GrpcSink(url=f"rerun+http://127.0.0.1:{options.port}/proxy"))
        elif options.live is not None:
            sinks.append(rr.GrpcSink(url=viewer_url(options.live)))
    except Exception as exc:
        description["live_error"] = f"{type(exc).__name__}: {exc}"
    stream.set_sinks(*sinks, default_blueprint=run_blueprint())
    stream.send_recording_name(f"{folder.name}: {scene.name}")
    return stream, description


__all__ = [
    "RRD_FILE",
    "SPAWN",
    "NullRecorder",
    "RunRecorder",
    "ViewError",
    "ViewOptions",
    "open_recorder",
    "rerun_available",
    "viewer_url",
]
