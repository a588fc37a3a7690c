"""The run's recorder: every step into a Rerun recording (``run.rrd``, and a live viewer).

The runner calls `RunRecorder.on_start` before the first step, `RunRecorder.on_step` after
each step is logged, and `RunRecorder.on_end` once the run has ended, whatever ended it. The
step's values are logged on the timeline ``step`` at k (and ``run_time``); the meshes and
cables, read after the step, are the state the next reading sees and go at k + 1 (at 0 the
state before the first step).

The run's thread only copies the step's record and, when the meshes are due, the node
positions and tensions; the recorder's own thread (`LogWorker`) encodes and logs them, and
Rerun's SDK writes and sends from its threads. When that thread falls behind, due meshes
are skipped (counted in the summary), never waited for. A failure of the recording is
noted in the summary and stops the recording, never the run.
"""

from __future__ import annotations

import functools
import threading
import time
from collections.abc import Callable
from typing import Any, Concatenate, NamedTuple, ParamSpec

import numpy as np

from softservo.control.records import StepRecord
from softservo.view import colors, paths, series
from softservo.view.geometry import Body
from softservo.view.threads import restore_normal
from softservo.view.worker import CLOSE_TIMEOUT_S, LogWorker

P = ParamSpec("P")

#: Displacement (m) drawn with the colour map's top when the path gives no scale.
MIN_DISPLACEMENT_SCALE = 1e-3
#: Tension (N) drawn with the colour map's top at least.
MIN_TENSION_SCALE = 1.0
#: Pressure (Pa) drawn with the colour map's top for a cavity without a largest input.
DEFAULT_PRESSURE_SCALE = 50e3
#: Jobs queued for the recorder's thread beyond which a due mesh frame is skipped.
MAX_PENDING_JOBS = 32


class BodyState(NamedTuple):
    """The bodies' node positions (m) and cable tensions (N) at one step (None: no body)."""

    model_x: np.ndarray | None
    model_tension: np.ndarray | None
    plant_x: np.ndarray | None
    plant_tension: np.ndarray | None


def _guarded(
    method: Callable[Concatenate[RunRecorder, P], None],
) -> Callable[Concatenate[RunRecorder, P], None]:
    """Run a hook in the run's thread unless the recording failed; a failure stops it."""

    @functools.wraps(method)
    def wrapper(self: RunRecorder, *args: P.args, **kwargs: P.kwargs) -> None:
        if self.failure is not None:
            return
        try:
            method(self, *args, **kwargs)
        except Exception as exc:  # the recording is an aid: it must not stop the run
            self._failure = f"{type(exc).__name__}: {exc}"

    return wrapper


class RunRecorder:
    """Logs a run into a `rerun.RecordingStream` from a thread of its own.

    Parameters
    ----------
    stream : rerun.RecordingStream
        The recording, its sinks set.
    model : Body or None
        The controller's model (None: no mesh to draw).
    plant : Body or None
        The simulated robot's own FEM body (None on hardware or a plant without a mesh).
    path : numpy.ndarray
        The desired path d_k (m), shape (n, n_effector_dofs), drawn whole.
    cable_names : list of str
        Names of the inputs' series.
    every : int
        Log the meshes and cables every N steps.
    description : dict
        What the summary says of the recording (file, live view).
    """

    def __init__(
        self,
        stream: Any,
        model: Body | None,
        plant: Body | None,
        path: np.ndarray,
        cable_names: list[str],
        every: int = 1,
        description: dict[str, Any] | None = None,
    ) -> None:
        import rerun as rr

        self.rr = rr
        self._idle = threading.Event()
        self._idle.set()
        # Every log and send of the recorder's jobs waits for the period's idle time: a job
        # still running when a paced period starts stops at its next call instead of taking
        # the interpreter back each time the loop releases it (in every solve, every small
        # NumPy call), which cost the loop's 3-vector norms 0.2 ms each at 240 Hz.
        self.stream = GatedStream(stream, self._idle)
        self.model, self.plant = model, plant
        self.path = np.asarray(path, dtype=np.float64)
        self.cable_names = list(cable_names)
        self.every = int(every)
        self.description = dict(description or {})
        self.idle_threads: list[int] = []  # lowered to idle priority for a paced run
        self.steps = 0
        self.skipped_meshes = 0
        self._failure: str | None = None
        self._last_bodies = -1
        self._rest: np.ndarray | None = None
        self._displacement = colors.ColorScale("viridis", MIN_DISPLACEMENT_SCALE)
        self._tension = colors.ColorScale("coolwarm", MIN_TENSION_SCALE)
        self._batch = series.Batch()
        self._run_time = 0.0
        self._styled = False
        self.worker = LogWorker(gate=self._idle)

    @property
    def failure(self) -> str | None:
        """What stopped the recording ("Type: message"), None while it goes on."""
        return self._failure or self.worker.failure

    # The runner's hooks, in the run's thread: copy, queue, return.
    @_guarded
    def on_start(self) -> None:
        """Queue what does not change (surfaces, the path, series names), then the state at 0."""
        self._last_bodies = 0
        self.worker.submit(self._start, self._state())

    @_guarded
    def on_step(
        self,
        record: StepRecord,
        truth: np.ndarray | None = None,
        tension: np.ndarray | None = None,
        extra: dict[str, Any] | None = None,
    ) -> None:
        """Queue one step (``truth`` and ``tension``: the simulated robot's, None on hardware)."""
        k = int(record.step)
        extra = {key: v for key, v in (extra or {}).items() if key in ("wall_time", "clamped")}
        truth = None if truth is None else np.array(truth, dtype=np.float64)
        tension = None if tension is None else np.array(tension, dtype=np.float64)
        state = None
        if (k + 1) % self.every == 0:
            if self.worker.pending < MAX_PENDING_JOBS:
                state, self._last_bodies = self._state(), k + 1
            else:  # the recorder's thread is behind: this frame is not worth the wait
                self.skipped_meshes += 1
        self.steps = k + 1
        self.worker.submit(self._step, record, truth, tension, extra)
        if state is not None:  # one job per body: the gate is checked between them
            self.worker.submit(self._log_model, k + 1, state)
            self.worker.submit(self._log_plant, k + 1, state)
        self._idle.set()  # the step is done: the recorder may work until the next one

    def pause(self) -> None:
        """A paced period's work starts: the recorder starts no job until `on_step`."""
        self._idle.clear()

    def on_end(self, ended: str) -> None:
        """Queue the run's end (and the final meshes if not logged); write all; close the file."""
        restore_normal(self.idle_threads)  # the rest is written at the normal priority
        self._queue_end(ended)
        if not self.worker.close():
            self._failure = self.failure or (
                f"the recording was not written within {CLOSE_TIMEOUT_S:g} s of the run's end"
            )
        try:
            self.stream.flush()
            self.stream.disconnect()
        except Exception as exc:  # closing the file: still the run is not the recording's
            self._failure = self.failure or f"{type(exc).__name__}: {exc}"

    def summary(self) -> dict[str, Any]:
        """What the run's summary says of its recording."""
        return {
            **self.description,
            "every": self.every,
            "skipped_meshes": self.skipped_meshes,
            "error": self.failure,
        }

    @_guarded
    def _queue_end(self, ended: str) -> None:
        state = self._state() if self._last_bodies != self.steps else None
        self.worker.submit(self._end, ended, self.steps, state)

    def _state(self) -> BodyState:
        """A copy of the bodies' state now (the run's thread goes on changing it)."""
        m, p = self.model, self.plant
        return BodyState(
            None if m is None else np.array(m.positions(), dtype=np.float64),
            None if m is None else np.array(m.tension(), dtype=np.float64),
            None if p is None else np.array(p.positions(), dtype=np.float64),
            None if p is None else np.array(p.tension(), dtype=np.float64),
        )

    # The jobs, in the recorder's thread.
    def _start(self, state: BodyState) -> None:
        rr, log = self.rr, self.stream.log
        self.stream.set_time(paths.STEP_TIMELINE, sequence=0)
        self.stream.set_time(paths.TIME_TIMELINE, duration=0.0)
        if self.model is not None:
            self._rest = state.model_x
            tri = self.model.triangles
            log(paths.MODEL_MESH, rr.Mesh3D.from_fields(triangle_indices=tri), static=True)
        if self.plant is not None:
            mesh = rr.Mesh3D.from_fields(
                triangle_indices=self.plant.triangles, albedo_factor=colors.PLANT_COLOR
            )
            log(paths.PLANT_MESH, mesh, static=True)
        self._scales(state)
        series.static_series(rr, log, self.cable_names)
        if len(self.path) and _in_3d(self.path):
            strip = self.path.reshape(len(self.path), -1, 3).transpose(1, 0, 2)
            line = rr.LineStrips3D(strip, colors=colors.PATH_COLOR, radii=rr.Radius.ui_points(1.5))
            log(paths.DESIRED_PATH, line, static=True)
        self._log_bodies(state)

    def _step(
        self,
        record: StepRecord,
        truth: np.ndarray | None,
        tension: np.ndarray | None,
        extra: dict[str, Any],
    ) -> None:
        rr = self.rr
        k = int(record.step)
        self._run_time = float(extra.get("wall_time", self._run_time))
        self.stream.set_time(paths.STEP_TIMELINE, sequence=k)
        self.stream.set_time(paths.TIME_TIMELINE, duration=self._run_time)
        points = series.step_points(record, truth)
        if not self._styled:  # the points this run has (no truth on hardware), styled once
            series.static_points(rr, self.stream.log, points)
            self._styled = True
        values = points | series.step_scalars(record, truth, tension)
        now = time.monotonic()
        self._batch.add(k, self._run_time, values, now)
        if self._batch.due(now):
            self._batch.send(rr, self.stream)
        series.log_events(rr, self.stream.log, record, extra)

    def _log_model(self, k: int, state: BodyState) -> None:
        self.stream.set_time(paths.STEP_TIMELINE, sequence=k)
        self._log_bodies(state._replace(plant_x=None))

    def _log_plant(self, k: int, state: BodyState) -> None:
        self.stream.set_time(paths.STEP_TIMELINE, sequence=k)
        self._log_bodies(state._replace(model_x=None))

    def _end(self, ended: str, steps: int, state: BodyState | None) -> None:
        self._batch.send(self.rr, self.stream)
        self.stream.set_time(paths.STEP_TIMELINE, sequence=steps)
        if state is not None:
            self._log_bodies(state)
        level = "INFO" if ended == "completed" else "ERROR" if "error" in ended else "WARN"
        self.stream.log(paths.EVENTS, self.rr.TextLog(f"run ended: {ended}", level=level))

    def _scales(self, state: BodyState) -> None:
        """Colour scales fixed for the whole run, so that colours compare across steps."""
        if self.model is not None and len(self.path) and _in_3d(self.path):
            points = self.path.reshape(len(self.path), -1, 3)
            span = float(np.max(np.linalg.norm(points - points[0], axis=2)))
            if np.isfinite(span):
                top = max(span, MIN_DISPLACEMENT_SCALE)
                self._displacement = colors.ColorScale("viridis", top)
        tensions = [
            t[: len(b.cable_names)]  # the cables' (the cavities' pressures follow them)
            for t, b in ((state.model_tension, self.model), (state.plant_tension, self.plant))
            if t is not None and b is not None
        ]
        if tensions:
            rest = max(float(np.max(t, initial=0.0)) for t in tensions)
            top = max(MIN_TENSION_SCALE, 3.0 * rest) if np.isfinite(rest) else MIN_TENSION_SCALE
            self._tension = colors.ColorScale("coolwarm", top)

    def _log_bodies(self, state: BodyState) -> None:
        """The meshes and cables of ``state``, at the stream's current step."""
        rr, log = self.rr, self.stream.log
        if self.model is not None and state.model_x is not None:
            x = state.model_x
            rest = self._rest if self._rest is not None else x
            shift = np.linalg.norm(x - rest, axis=1)
            vertex = self._displacement(shift[self.model.surface_nodes])
            mesh = rr.Mesh3D.from_fields(
                vertex_positions=self.model.surface(x), vertex_colors=vertex
            )
            log(paths.MODEL_MESH, mesh)
            log(paths.MODEL_CABLES, self._cables(self.model, x, state.model_tension))
            self._cavities(paths.MODEL_CAVITIES, self.model, x, state.model_tension)
        if self.plant is not None and state.plant_x is not None:
            x = state.plant_x
            log(paths.PLANT_MESH, rr.Mesh3D.from_fields(vertex_positions=self.plant.surface(x)))
            log(paths.PLANT_CABLES, self._cables(self.plant, x, state.plant_tension))
            self._cavities(paths.PLANT_CAVITIES, self.plant, x, state.plant_tension)

    def _cavities(self, root: str, body: Body, x: np.ndarray, inputs: np.ndarray | None) -> None:
        """Each cavity's wall now, coloured by its pressure (the inputs after the cables)."""
        n = len(body.cable_names)
        for i, cavity in enumerate(body.cavities):
            pressure = float(inputs[n + i]) if inputs is not None and len(inputs) > n + i else 0.0
            top = cavity.max_input if np.isfinite(cavity.max_input) else DEFAULT_PRESSURE_SCALE
            color = colors.ColorScale("magma", max(top, 1.0))(np.array([pressure]))[0]
            mesh = self.rr.Mesh3D(
                vertex_positions=cavity.vertices(x),
                triangle_indices=cavity.triangles,
                albedo_factor=(*color.tolist(), 200),
            )
            self.stream.log(f"{root}/{cavity.name}", mesh)

    def _cables(self, body: Body, x: np.ndarray, tension: np.ndarray | None) -> Any:
        n = len(body.cable_names)
        tension = np.zeros(n) if tension is None else tension[:n]
        labels = [f"{n} {t:.2f} N" for n, t in zip(body.cable_names, tension, strict=True)]
        return self.rr.LineStrips3D(
            body.cables(x),
            colors=self._tension(tension),
            labels=labels,
            radii=self.rr.Radius.ui_points(2.5),
        )


class GatedStream:
    """A Rerun recording stream whose ``log`` and ``send_columns`` wait until ``gate`` is set.

    Everything else (``set_time``, ``flush``, ``disconnect``...) is the stream's own.
    """

    def __init__(self, stream: Any, gate: threading.Event) -> None:
        self._stream, self._gate = stream, gate

    def log(self, *args: Any, **kwargs: Any) -> Any:
        """The stream's ``log``, once the gate is open."""
        self._gate.wait()
        return self._stream.log(*args, **kwargs)

    def send_columns(self, *args: Any, **kwargs: Any) -> Any:
        """The stream's ``send_columns``, once the gate is open."""
        self._gate.wait()
        return self._stream.send_columns(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._stream, name)


def _in_3d(path: np.ndarray) -> bool:
    """Whether a path is in points (3 coordinates each), not in a run's servoed coordinates."""
    return path.ndim == 2 and path.shape[1] % 3 == 0


class NullRecorder:
    """The recorder of a run that records nothing (rerun-sdk missing, or recording off).

    Parameters
    ----------
    note : str
        Why nothing is recorded (the run's summary says it).
    """

    failure = None

    def __init__(self, note: str) -> None:
        self.note = note

    def on_start(self) -> None:
        """Nothing to record."""

    def on_step(self, *args: Any, **kwargs: Any) -> None:
        """Nothing to record."""

    def pause(self) -> None:
        """Nothing to record."""

    def on_end(self, ended: str) -> None:
        """Nothing to record."""

    def summary(self) -> dict[str, Any]:
        """The note that nothing was recorded."""
        return {"file": None, "note": self.note}
